import os
import sys
from pathlib import Path

os.environ.setdefault("MPLBACKEND", "Agg")

ROOT = Path(__file__).resolve().parents[1]
# The sims and the benchmark are scripts, not a package; tests import their functions.
sys.path.insert(0, str(ROOT / "sims"))
sys.path.insert(0, str(ROOT / "benchmarks"))
