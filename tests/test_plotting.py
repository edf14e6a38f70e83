"""The run's figures (drake_inspect/viz/plots.py)."""

import types
from pathlib import Path

import numpy as np
from PIL import Image

from drake_inspect.scenario import load_scenario
from drake_inspect.sensing.target import Target
from drake_inspect.viz import plots as plotting

SCENARIOS = Path(__file__).resolve().parents[1] / "sims" / "scenarios"


def _tumbling_run(steps: int = 12):
    """The fields plot_viewing_directions reads, as a tumbling closed-loop run holds them."""
    scenario = load_scenario(SCENARIOS / "tumbling.yaml")
    target = plotting.MeasurementModel.from_scenario(scenario).target
    times = scenario.time_step_s * np.arange(steps)
    angles = np.linspace(0.0, 1.5, steps)
    states = np.zeros((steps, 6))
    states[:, :3] = 0.06 * np.column_stack([np.cos(angles), np.sin(angles), 0.3 * np.ones(steps)])
    visible = (np.random.default_rng(5).random((steps, target.num_points)) > 0.3).astype(float)
    visible[0] = 0.0
    rotations = np.array([target.rotation(t) for t in times])
    return types.SimpleNamespace(
        scenario=scenario, times_s=times, states=states, visible=visible, target_rotations=rotations
    )


def _pixels(path: Path) -> np.ndarray:
    return np.asarray(Image.open(path).convert("RGB"))


def test_viewing_directions_turn_by_the_runs_rotations_without_recomputing_them(tmp_path, monkeypatch):
    run = _tumbling_run()
    recomputed = types.SimpleNamespace(**{**vars(run), "target_rotations": None})
    plotting.plot_viewing_directions(recomputed, tmp_path / "from_the_model.png")

    def no_model_rotations(self, time_s):
        raise AssertionError("the run holds R(t_i): the target model must not be asked again")

    monkeypatch.setattr(Target, "rotation", no_model_rotations)
    plotting.plot_viewing_directions(run, tmp_path / "from_the_run.png")
    # The same figure, to the pixel, as the one the model's rotations give.
    np.testing.assert_array_equal(_pixels(tmp_path / "from_the_run.png"), _pixels(tmp_path / "from_the_model.png"))
    # And the run's rotations are the ones used: the inverse rotations draw other directions.
    turned = types.SimpleNamespace(**{**vars(run), "target_rotations": np.transpose(run.target_rotations, (0, 2, 1))})
    plotting.plot_viewing_directions(turned, tmp_path / "turned.png")
    assert np.any(_pixels(tmp_path / "turned.png") != _pixels(tmp_path / "from_the_run.png"))
