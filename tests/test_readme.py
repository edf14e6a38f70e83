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
