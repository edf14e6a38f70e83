"""points.csv: the estimates and covariances the controller used, per step and point."""

import csv

import inspection_diagram
import numpy as np

from drake_inspect.scenario import Scenario
from drake_inspect.sim.closed_loop import run_closed_loop
from drake_inspect.sim.outputs import POINTS_COLUMNS, write_points_csv


def _short(seed: int, duration_s: float = 240.0) -> Scenario:
    scenario = Scenario()
    scenario.sensor.noise_seed = seed
    scenario.duration_orbits = duration_s / scenario.plant.orbital_period_s
    return scenario


def _read(path):
    with open(path, newline="") as stream:
        rows = list(csv.reader(stream))
    return tuple(rows[0]), np.array(rows[1:], dtype=float)


def test_points_csv_has_the_posterior_and_the_error_of_every_step_and_point(tmp_path):
    run = run_closed_loop(_short(0))
    paths = inspection_diagram.write_outputs(run, tmp_path, plots=False)
    assert tmp_path / "points.csv" in paths
    header, table = _read(tmp_path / "points.csv")
    assert header == POINTS_COLUMNS
    steps, points = len(run.times_s), 8
    assert table.shape == (steps * points, len(POINTS_COLUMNS))
    np.testing.assert_array_equal(table[:, 0], np.repeat(run.times_s, points))  # sorted by time then point
    np.testing.assert_array_equal(table[:, 1], np.tile(np.arange(points), steps))
    np.testing.assert_array_equal(table[:, 2], [0] * points + [1] * points * (steps - 1))
    blocks = run.covariance_km2.reshape(steps * points, 3, 3)
    upper = np.column_stack([blocks[:, r, c] for r, c in [(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)]])
    np.testing.assert_array_equal(table[:, 3:9], upper)
    # At t_0 the prior I_3 per point, and the estimate starts at the truth.
    np.testing.assert_array_equal(table[:points, 3:9], [[1, 0, 0, 1, 0, 1]] * points)
    np.testing.assert_array_equal(table[:points, 9:], 0.0)
    # Later the error is the posterior estimate minus truth, of the size the covariance says.
    errors = table[points:, 9:]
    np.testing.assert_allclose(errors, (run.estimates_km - run.true_points_km)[1:].reshape(-1, 3))
    assert np.all(errors != 0)
    assert np.all(np.abs(errors) < 6 * np.sqrt(table[points:, [3, 6, 8]]))


def test_noise_seed_changes_points_csv(tmp_path):
    texts = []
    for seed in (0, 1):
        run = run_closed_loop(_short(seed, 180.0))
        path = tmp_path / f"points_{seed}.csv"
        write_points_csv(run, path)
        texts.append(_read(path)[1])
    # Same times, points and flags; the measurement noise moves the estimates.
    np.testing.assert_array_equal(texts[0][:, :3], texts[1][:, :3])
    assert np.all(texts[0][8:, 9:] != texts[1][8:, 9:])
