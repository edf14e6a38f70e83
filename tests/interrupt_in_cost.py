"""sims/inspection_diagram.py with a signal sent from inside the MPC's covariance cost (for tests/test_interrupts.py).

    python tests/interrupt_in_cost.py SIGNUM [inspection_diagram arguments]

The third evaluation of the full-block program's covariance cost (mpc.prediction.BlockCovariance),
which SNOPT calls through Drake's solver wrapper, sends SIGNUM to this process and runs on: Python
runs the signal's handler there, inside the cost, before the evaluation returns to the solver.
"""

import os
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "sims"))

import inspection_diagram  # noqa: E402

from drake_inspect.mpc import prediction  # noqa: E402

signum = int(sys.argv[1])
cost = prediction.BlockCovariance._covariance_cost  # AttributeError (loud) if it is renamed
calls = 0


def signalling_cost(self, x, with_jacobian):
    global calls
    calls += 1
    if calls == 3:
        print(f"sending signal {signum} inside the covariance cost", file=sys.stderr, flush=True)
        os.kill(os.getpid(), signum)
    return cost(self, x, with_jacobian)


prediction.BlockCovariance._covariance_cost = signalling_cost
sys.exit(inspection_diagram.main(sys.argv[2:]))
