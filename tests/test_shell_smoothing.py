"""benchmarks/shell_smoothing.py: the shell rows' sigma set for a run, and restored."""

import json
import math
from pathlib import Path

import numpy as np
import shell_smoothing

import drake_inspect.mpc.terminal_set as terminal_set
from drake_inspect.dynamics.hcw import HcwPlantParams, natural_motion_state

N_RAD_S = HcwPlantParams().mean_motion_rad_s


def test_the_rows_read_sigma_when_called(monkeypatch):
    # The benchmark sets the module's constant: a circle (1 + sigma / 4) rho meets the inner row at its edge.
    monkeypatch.setattr(terminal_set, "SHELL_SMOOTHING", 0.05)
    radius = 0.05 * (1 + 0.05 / 4)
    circle = natural_motion_state(radius / 2, radius / 2 * math.sqrt(3), 0.0, 0.0, 0.0, N_RAD_S)
    values, _ = terminal_set.shell_rows(circle / np.array([1.0] * 3 + [N_RAD_S] * 3), 0.05, 0.2)
    # 2 ((1 + sigma/4)^2 - 1) - sigma = sigma^2 / 8 exactly on this circle: 3.1e-4, against sigma = 0.05.
    np.testing.assert_allclose(values[0], 0.05**2 / 8, rtol=1e-9)


def test_a_short_sweep_writes_its_table_and_restores_sigma(tmp_path, capsys):
    shipped = terminal_set.SHELL_SMOOTHING
    code = shell_smoothing.main(["--orbits", "0.02", "--sigmas", "0.03", "--output-dir", str(tmp_path)])
    assert code == 0
    assert terminal_set.SHELL_SMOOTHING == shipped
    record = json.loads((tmp_path / "shell_smoothing.json").read_text())
    assert [row["sigma"] for row in record["rows"]] == [0.03, 0.03]
    assert record["shipped_sigma"] == shipped
    assert record["provenance"]["commit"] and len(record["provenance"]["load_average"]) == 3
    table = [line for line in capsys.readouterr().out.splitlines() if line.startswith("| ")]
    assert len(table) == 2 + len(record["rows"])
    assert all(row["timing"]["solve"]["steps"] == 2 for row in record["rows"])


def test_docs_quote_the_benchmark_json():
    root = Path(__file__).resolve().parents[1]
    record = json.loads((root / "docs" / "stability_shell_smoothing.json").read_text())
    text = (root / "docs" / "stability.md").read_text()
    assert "\n".join(shell_smoothing.table_lines(record["rows"])) in text
    # The docs' table is of the shipped sigma, among the others.
    assert record["shipped_sigma"] == terminal_set.SHELL_SMOOTHING
    assert terminal_set.SHELL_SMOOTHING in [row["sigma"] for row in record["rows"]]
