"""IPOPT (interior point): Table 1's settings, with the bounds kept exact."""

from pydrake.solvers import CommonSolverOption, IpoptSolver, SolverOptions

from drake_inspect.mpc.params import SolverParams
from drake_inspect.mpc.solvers.base import ProgramHints, SolverBackend


def options(params: SolverParams, print_file: str, hints: ProgramHints) -> SolverOptions:
    sid = IpoptSolver.id()
    options = SolverOptions()
    options.SetOption(sid, "max_iter", params.max_iterations)
    options.SetOption(sid, "tol", params.ipopt_tolerance)
    options.SetOption(sid, "constr_viol_tol", params.constraint_tolerance)
    # IPOPT may stop at an "acceptable" point, which Drake reports as solved;
    # by default such a point may violate constraints by 1e-2.
    options.SetOption(sid, "acceptable_constr_viol_tol", params.constraint_tolerance)
    # Keep variable bounds exact, so thrust never leaves [-u_max, u_max].
    options.SetOption(sid, "bound_relax_factor", 0.0)
    options.SetOption(sid, "print_level", 0)
    options.SetOption(sid, "sb", "yes")
    options.SetOption(CommonSolverOption.kPrintFileName, print_file)
    if hints.objective_scale is not None:
        # An unscaled program (the literal transcription) is told its objective's unit.  Without it IPOPT
        # stops with J* up to 2e-3 (relative) above the optimum.
        options.SetOption(sid, "obj_scaling_factor", hints.objective_scale)
    return options


BACKEND = SolverBackend(
    name="ipopt",
    make=IpoptSolver,
    options=options,
    iteration_pattern=rb"Number of Iterations\.+:\s+(\d+)",
    appends_print_file=False,
)
