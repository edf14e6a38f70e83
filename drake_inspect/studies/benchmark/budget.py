"""How much of each measurement a benchmark run does: the full budget and the quick one.

The sections' parameters are data here (python-control's asv benchmarks put theirs in a function's
``.params``): the solvers compared, the horizons and point counts of the growth series, the steps of every
run.  A section's functions read nothing else.
"""

from __future__ import annotations

import dataclasses

#: The solvers every section compares (the targets name them).
SOLVERS = ("snopt", "ipopt")
#: Sections of the benchmark: "paper" (Table 1's scenario) and "geometry" (camera.yaml and sunlit.yaml).
SECTIONS = ("paper", "geometry")


@dataclasses.dataclass
class Budget:
    """How much of each measurement a run does (steps are MPC steps of dt = 60 s)."""

    paper_steps: int | None  # steps of the paper's closed loops; None: the scenario's one orbit (93)
    literal_steps: int | None  # literal closed-loop steps (and reference-accuracy inputs); None: the whole run
    scaling_steps: int  # closed-loop steps per horizon / point count
    literal_scaling_steps: int  # literal solves per horizon / point count
    literal_point_counts: tuple[int, ...]
    literal_horizons: tuple[int, ...]
    closed_loop_repeats: int  # runs of each project closed loop (the machine is noisy)
    horizons: tuple[int, ...] = (8, 16, 32, 64)
    warm_start_solvers: tuple[str, ...] = SOLVERS  # of the warm-against-cold replays
    point_counts: tuple[int, ...] = (8, 64, 512)
    # The geometry section: closed-loop steps of camera.yaml and sunlit.yaml (None: their one orbit),
    # states of the project's SNOPT loop the literal solves, and the point-growth runs.
    geometry_steps: int | None = None
    geometry_literal_steps: int = 6
    geometry_point_steps: int = 10
    geometry_point_counts: tuple[int, ...] = (8, 26, 98)  # 8: the cube's corners; more: cube_face_points
    geometry_solvers: tuple[str, ...] = SOLVERS  # of the closed loops and the literal (SNOPT's loop is always run)
    geometry_literal_max_iterations: int | None = None  # the literal's iteration limit; None: the scenario's (200)

    def validate(self) -> None:
        """Raises ValueError naming the field that cannot give a measurement."""
        optional = ("paper_steps", "literal_steps", "geometry_steps", "geometry_literal_max_iterations")
        for name in optional:
            value = getattr(self, name)
            if value is not None and value < 1:
                raise ValueError(f"budget.{name} must be >= 1 or None, got {value}")
        required = ("scaling_steps", "literal_scaling_steps", "closed_loop_repeats", "geometry_literal_steps")
        for name in (*required, "geometry_point_steps"):
            if getattr(self, name) < 1:
                raise ValueError(f"budget.{name} must be >= 1, got {getattr(self, name)}")
        for name in ("warm_start_solvers", "geometry_solvers"):
            if not set(getattr(self, name)) <= set(SOLVERS):
                raise ValueError(f"budget.{name} must be a subset of {SOLVERS}, got {getattr(self, name)}")
        if "snopt" not in self.warm_start_solvers:
            raise ValueError(f"budget.warm_start_solvers must hold snopt (its targets), got {self.warm_start_solvers}")


# The literal program at 512 points (12k variables) did not finish one IPOPT solve in six minutes; its
# solve time grows faster than linearly in N, so N = 64 is left out too.
FULL = Budget(None, None, 10, 1, (8, 64), (8, 16, 32), 5)
# Every part of every section on the fewest steps that still run it and fill its records (a smoke run: its
# numbers are not the measurement).  11 paper steps reach station keeping (t >= 600 s), where the second
# horizon series starts; one literal step, the loops' common first input, where both formulations converge;
# two sizes per growth series give an exponent; the warm-against-cold replay with SNOPT alone (IPOPT's cold
# starts take most of a second each).  The geometry literal at one state, with SNOPT stopped at 10
# iterations (from the loops' states it runs to its limit of 200, 7 to 20 s a solve; IPOPT takes longer;
# the full run has both), and 8 and 26 points (98 took minutes a solve with the full-block program).
QUICK = Budget(
    paper_steps=11,
    literal_steps=1,
    scaling_steps=2,
    literal_scaling_steps=1,
    literal_point_counts=(8,),
    literal_horizons=(8,),
    closed_loop_repeats=1,
    horizons=(8, 16),
    warm_start_solvers=("snopt",),
    point_counts=(8, 64),
    geometry_steps=2,
    geometry_literal_steps=1,
    geometry_point_steps=1,
    geometry_point_counts=(8, 26),
    geometry_solvers=("snopt",),
    geometry_literal_max_iterations=10,
)
