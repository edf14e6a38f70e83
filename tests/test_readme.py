import re
from pathlib import Path

import numpy as np

README = Path(__file__).resolve().parents[1] / "README.md"
ORBITAL_TRUTH = README.parent / "docs" / "orbital_truth.md"


def _run_snippet(path: Path, marker: str) -> dict:
    """Runs the python block between <!-- marker --> and <!-- /marker --> of ``path``; returns its namespace."""
    block = re.search(rf"<!-- {marker} -->\s*```python\n(.*?)```\s*<!-- /{marker} -->", path.read_text(), re.S)
    assert block is not None, f"{path.name} lost its {marker}"
    namespace: dict = {}
    exec(compile(block.group(1), path.name, "exec"), namespace)
    return namespace


def test_readme_reuse_snippet_runs():
    assert _run_snippet(README, "reuse-snippet")["traces"][0] == 24.0


def test_orbital_plant_snippet_runs():
    # The OrbitalPlant in a diagram of its own: one orbit under J2 moves an HCW-closed 100 m orbit by metres
    # (its own assertion); here, that the log is the plant's LVLH state over the orbit.
    namespace = _run_snippet(ORBITAL_TRUTH, "orbital-plant-snippet")
    states = namespace["states"]
    assert states.shape == (93, 6)  # t = 0, 60, ..., 5520 s
    assert 0.05 < np.linalg.norm(states[0, :3]) < 0.25  # the 100 m NMC: 100 to 200 m from the target


def test_readme_names_the_two_commands_and_ci_runs_the_test_one():
    text = README.read_text()
    ci = (README.parent / ".ci" / "run").read_text()
    main = ".venv/bin/python sims/inspection_diagram.py"
    tests = '.venv/bin/pip install -e ".[test]" && .venv/bin/python -m pytest'
    assert main in text and tests in text
    assert tests in ci


def test_the_exit_code_table_is_the_codes_and_constants_the_sims_use():
    from drake_inspect.cli import runner
    from drake_inspect.sim.closed_loop import MAX_RECOVERY_SHARE, MAX_TERMINAL_COVARIANCE_MISS

    table = re.search(r"<!-- exit-codes:.*?-->\n(.*?)<!-- /exit-codes -->", README.read_text(), re.S)
    assert table is not None, "README lost its exit-code table"
    codes = [row.split("|")[1].strip() for row in table.group(1).strip().splitlines()[2:]]
    expected = [0, runner.INPUT_ERROR_EXIT_CODE, runner.UNSAFE_EXIT_CODE, runner.WORKER_DIED_EXIT_CODE]
    expected += [runner.INSPECTION_MISSED_EXIT_CODE]
    assert codes == [str(code) for code in expected] + ["130 / 143"]
    assert f"above {MAX_TERMINAL_COVARIANCE_MISS:g} Gamma_f (`MAX_TERMINAL_COVARIANCE_MISS`)" in table.group(1)
    assert f"more than {MAX_RECOVERY_SHARE:.0%} of the steps (`MAX_RECOVERY_SHARE`" in README.read_text()
