import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_reuse_snippet_runs():
    text = README.read_text()
    block = re.search(r"<!-- reuse-snippet -->\s*```python\n(.*?)```\s*<!-- /reuse-snippet -->", text, re.S)
    assert block is not None, "README lost its reuse snippet"
    namespace: dict = {}
    exec(compile(block.group(1), "README.md", "exec"), namespace)
    assert namespace["traces"][0] == 24.0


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
