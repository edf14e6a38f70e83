import os
import signal
import sys
from pathlib import Path

os.environ.setdefault("MPLBACKEND", "Agg")
# A non-interactive shell starts background jobs with SIGINT ignored, and Python then leaves it so: pytest run
# that way (`pytest &`) would see every Ctrl-C test fail.  The tests' own handler is reset to the default by exec
# in every child they start, so the sims under test get Python's KeyboardInterrupt as from a terminal.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

ROOT = Path(__file__).resolve().parents[1]
# The sims and the benchmark are scripts, not a package; tests import their functions.
sys.path.insert(0, str(ROOT / "sims"))
sys.path.insert(0, str(ROOT / "benchmarks"))
