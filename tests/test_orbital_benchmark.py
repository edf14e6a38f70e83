"""The orbital benchmarks: the closed loop's twins (HCW truth, blind to the shadow) and the docs' tables."""

import json
import re
from pathlib import Path

import orbital_closed_loop as bench
import orbital_truth
import pytest

from drake_inspect.scenario import load_scenario

DOCS = Path(__file__).resolve().parents[1] / "docs"


def test_the_hcw_twin_changes_the_truth_only():
    for name in ("j2.yaml", "eccentric.yaml"):
        scenario = load_scenario(bench.SCENARIOS / name)
        dut = bench.hcw_twin(scenario)
        assert scenario.plant.orbital and dut.plant.model == "hcw" and dut.plant.eccentricity == 0.0
        # Everything but the truth is the scenario's: the MPC, its margin, the sensor, the duration.
        assert (dut.mpc, dut.sensor, dut.duration_s) == (scenario.mpc, scenario.sensor, scenario.duration_s)
        assert dut.plant.semi_major_axis_km == scenario.plant.semi_major_axis_km


def test_the_blind_twin_needs_a_shadow():
    scenario = load_scenario(bench.SCENARIOS / "eclipse.yaml")
    dut = bench.blind_twin(scenario)
    assert scenario.mpc.predict_shadow and not dut.mpc.predict_shadow and dut.sensor == scenario.sensor
    with pytest.raises(ValueError, match="mpc.predict_shadow: false needs a shadow"):
        bench.blind_twin(load_scenario(bench.SCENARIOS / "j2.yaml"))


def _block(text: str, marker: str) -> str:
    found = re.search(rf"<!-- {marker} -->\n(.*?)<!-- /{marker} -->", text, re.S)
    assert found is not None, f"docs/orbital_truth.md lost its {marker} block"
    return found.group(1)


def test_docs_tables_are_the_benchmarks_renderings():
    """docs/orbital_truth.md's tables are the benchmarks' markdown of the runs kept beside it: no number typed."""
    text = (DOCS / "orbital_truth.md").read_text()
    closed_loop = json.loads((DOCS / "orbital_closed_loop.json").read_text())
    assert _block(text, "orbital-closed-loop") == bench.markdown(closed_loop)
    open_loop = json.loads((DOCS / "orbital_truth_open_loop.json").read_text())
    assert _block(text, "orbital-open-loop") == orbital_truth.markdown(open_loop)


def test_docs_trace_sentences_are_the_runs():
    """The effort-and-traces bullet's numbers are the kept runs' second-half means and final traces."""
    text = " ".join((DOCS / "orbital_truth.md").read_text().split())
    runs = json.loads((DOCS / "orbital_closed_loop.json").read_text())
    late = {name: [runs[name][role]["late_max_point_trace_mean_km2"] for role in ("truth", "twin")] for name in runs}
    final = {name: [runs[name][role]["max_final_point_trace_km2"] for role in ("truth", "twin")] for name in runs}
    quoted = (
        f"Under J2 that mean is {late['j2'][0]:.3g} km^2 against the HCW twin's {late['j2'][1]:.3g} "
        f"({late['j2'][0] / late['j2'][1]:.3g} times)",
        f"The eccentric run's is the HCW twin's ({late['eccentric'][0]:.3g} against {late['eccentric'][1]:.3g})",
        f"its last step's {final['eccentric'][0] / final['eccentric'][1]:.3g} times is the phase",
        f"second-half means ({late['eclipse'][0]:.3g} and {late['eclipse'][1]:.3g} km^2)",
    )
    for sentence in quoted:
        assert sentence in text, sentence
