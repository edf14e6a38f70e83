"""The benchmark's targets as data: a name, the record field it reads, the comparison, the threshold, the meaning.

Every target is judged by :func:`judge` from the field of the report it names, so a value and its verdict
cannot disagree; one whose value is NaN (not measured in this run: no IPOPT literal in the quick budget, a
series of one size) is neither held nor missed.  Each target is a ratio or a count measured within one run
on one machine.
"""

from __future__ import annotations

import dataclasses
import math
import operator

from drake_inspect.studies.benchmark.geometry import GEOMETRY_SCENARIOS
from drake_inspect.studies.benchmark.records import TargetVerdict

COMPARISONS = {">=": operator.ge, "<=": operator.le, "<": operator.lt, "==": operator.eq}


@dataclasses.dataclass(frozen=True)
class Target:
    name: str
    field: str  # dotted path in a BenchmarkReport: attributes of records, keys of their dicts
    comparison: str  # a key of COMPARISONS: value <comparison> threshold holds
    threshold: float
    meaning: str

    def __post_init__(self):
        if self.comparison not in COMPARISONS:
            raise ValueError(f"target {self.name}: comparison must be one of {list(COMPARISONS)}: {self.comparison}")


PAPER_TARGETS = (
    Target("speedup_project_snopt_vs_literal_ipopt", "paper.speedup_project_snopt_vs_literal_ipopt", ">=", 20.0,
           "median solve per step of the paper's closed loop: literal IPOPT / project SNOPT"),
    Target("max_relative_value_difference",
           "paper.literal.ipopt.value_comparison.project_snopt.max_relative_difference",
           "<=", 1e-6, "J* of the literal IPOPT vs the project SNOPT on the literal loop's inputs, both converged"),
    Target("max_relative_value_difference_on_project_inputs", "paper.reference_accuracy.max_relative_difference",
           "<=", 1e-6, "J* of the literal IPOPT vs the project SNOPT on the project loop's inputs, both converged"),
    Target("warm_to_cold_median_iterations_snopt", "paper.warm_versus_cold.snopt.warm_to_cold_median_iterations",
           "<=", 0.5, "median SNOPT iterations, warm start (shifted plan) / the paper's zero-thrust guess"),
    Target("warm_to_cold_zero_plan_median_iterations_snopt",
           "paper.warm_versus_cold.snopt.warm_to_cold_zero_plan_median_iterations",
           "<=", 0.5, "median SNOPT iterations, warm start / an all-zero plan"),
    Target("horizon_growth_exponent_project_snopt", "paper.horizon_growth.project_snopt.growth_exponent",
           "<=", 1.0, "p of median solve ~ N^p, project SNOPT from x(t_0) (the approach)"),
    Target("horizon_growth_exponent_project_snopt_station_keeping",
           "paper.horizon_growth.project_snopt_station_keeping.growth_exponent",
           "<=", 1.0, "p of median solve ~ N^p, project SNOPT from t = 600 s (on the keep-out sphere)"),
    Target("point_growth_exponent_project_snopt", "paper.point_growth.project_snopt.growth_exponent",
           "<=", 1.0, "p of median time per call ~ a^p, project SNOPT, Gamma_f and R scaled by a/8"),
    Target("glue_fraction_project_snopt", "paper.project.snopt.glue_fraction",
           "<", 0.2, "share of the project SNOPT closed loop's wall time outside the solver (median of the runs)"),
    Target("between_samples_median_solve_ratio_snopt",
           "paper.safety.runs.between_samples_4_snopt.median_solve_ratio_to_paper",
           "<=", 1.5, "median SNOPT solve with keep-out at K = 4 sub-samples / the paper's (K = 0)"),
    Target("between_samples_continuous_dip_km_snopt", "paper.safety.runs.between_samples_4_snopt.continuous_dip_km",
           "<=", 1e-3, "km the continuous trajectory goes inside r_min with K = 4 (SNOPT)"),
)  # fmt: skip

GEOMETRY_TARGETS = tuple(
    target
    for name in GEOMETRY_SCENARIOS
    for target in (
        Target(f"geometry_{name}_converged_share_snopt", f"geometry.scenarios.{name}.project.snopt.converged_share",
               ">=", 0.98, f"share of {name}.yaml's project SNOPT steps at status 1"),
        Target(f"geometry_{name}_samples_inside_r_min_snopt",
               f"geometry.scenarios.{name}.project.snopt.samples_inside_r_min",
               "==", 0, f"samples of {name}.yaml's project SNOPT loop inside r_min"),
        Target(f"geometry_{name}_median_solve_ms_snopt", f"geometry.scenarios.{name}.project.snopt.solve.median_ms",
               "<=", 25.0, f"median solve per step of {name}.yaml's project SNOPT loop, ms"),
        Target(f"geometry_{name}_speedup_project_snopt_vs_literal_ipopt",
               f"geometry.scenarios.{name}.speedup_project_snopt_vs_literal_ipopt",
               ">=", 40.0,
               f"median solve per step on {name}.yaml: literal IPOPT (at the loop's states) / project SNOPT"),
    )
) + (
    Target("geometry_point_ratio_98_to_8_snopt", "geometry.point_growth.median_ratio_98_to_8", "<=", 12.0,
           "median solve per step on camera.yaml, project SNOPT: 98 face points / 8 corners"),
)  # fmt: skip

TARGETS = PAPER_TARGETS + GEOMETRY_TARGETS


def read_field(record, path: str):
    """The value at ``path`` (dotted: attributes of records, keys of dicts) in ``record``; None where a record
    on the way is None (its section was not run)."""
    value = record
    for part in path.split("."):
        if value is None:
            return None
        value = value[part] if isinstance(value, dict) else getattr(value, part)
    return value


def judge(report, targets: tuple[Target, ...] = TARGETS) -> list[TargetVerdict]:
    """The verdict of every target whose section ``report`` holds, in the table's order."""
    verdicts = []
    for target in targets:
        value = read_field(report, target.field)
        if value is None:
            continue
        value = float(value)
        held = None if math.isnan(value) else bool(COMPARISONS[target.comparison](value, target.threshold))
        verdicts.append(
            TargetVerdict(
                name=target.name,
                field=target.field,
                comparison=target.comparison,
                threshold=float(target.threshold),
                value=value,
                held=held,
                meaning=target.meaning,
            )
        )
    return verdicts
