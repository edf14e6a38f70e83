"""SNOPT (SQP): Table 1's settings and the tuning the project's programs measured."""

from pydrake.solvers import CommonSolverOption, SnoptSolver, SolverOptions

from drake_inspect.mpc.params import SolverParams
from drake_inspect.mpc.solvers.base import ProgramHints, SolverBackend

#: SNOPT keeps a dense quasi-Newton Hessian up to this many variables.  Past about 100 its
#: default is a limited-memory one (10 updates), which from N = 24 on stalls at the iteration
#: limit: riding the keep-out sphere leaves ~2N nearly flat directions that 10 updates cannot
#: hold.  A dense one costs O(n^2) and more per iteration; past ~400 variables that outweighs
#: the iterations it saves (measured on the paper run: benchmarks/mpc_solve.py).
FULL_MEMORY_MAX_VARIABLES = 400
#: "Superbasics limit" (and so reduced Hessian dimension) of the full-block program: SNOPT's default is
#: the nonlinear Jacobian variables + 1; uncapped it took about a third fewer major iterations on
#: replayed camera.yaml solves (docs/model.md, "Which program").
FULL_BLOCK_SUPERBASICS_LIMIT = 500
#: "Major step limit" (default 2) where the thrust bound is free: SNOPT's first quasi-Newton steps are
#: huge and leave the covariance constraint's region of validity (u* in the hundreds of N, iteration
#: limit); short steps converge.
FREE_THRUST_BOUND_STEP_LIMIT = 0.02


def options(params: SolverParams, print_file: str, hints: ProgramHints) -> SolverOptions:
    sid = SnoptSolver.id()
    options = SolverOptions()
    options.SetOption(sid, "Major iterations limit", params.max_iterations)
    options.SetOption(sid, "Major feasibility tolerance", params.constraint_tolerance)
    options.SetOption(sid, "Major optimality tolerance", params.optimality_tolerance)
    # The exit summary, which holds the iteration count, is printed at any level; the per-iteration
    # log and the solution listing SNOPT writes by default cost ~1.5 ms a solve.
    options.SetOption(sid, "Major print level", 0)
    options.SetOption(sid, "Minor print level", 0)
    options.SetOption(sid, "Solution", "No")
    if params.snopt_hessian_frequency > 0:
        options.SetOption(sid, "Hessian frequency", params.snopt_hessian_frequency)
    if hints.num_variables <= FULL_MEMORY_MAX_VARIABLES:
        options.SetOption(sid, "Hessian full memory", 0)
    options.SetOption(CommonSolverOption.kPrintFileName, print_file)
    if hints.full_blocks:
        options.SetOption(sid, "Superbasics limit", FULL_BLOCK_SUPERBASICS_LIMIT)
    if hints.free_thrust_bound:
        options.SetOption(sid, "Major step limit", FREE_THRUST_BOUND_STEP_LIMIT)
    return options


BACKEND = SolverBackend(
    name="snopt",
    make=SnoptSolver,
    options=options,
    iteration_pattern=rb"No\. of major iterations\s+(\d+)",
    appends_print_file=True,
)
