"""The run's figures (drake_inspect/viz/plots.py)."""

import types
from pathlib import Path

import numpy as np
from PIL import Image

from drake_inspect.scenario import load_scenario
from drake_inspect.sensing.target import Target, cube_corner_points
from drake_inspect.viz import plots as plotting
from drake_inspect.viz.figure_style import DPI
from drake_inspect.viz.geometry_figures import MAX_VISIBILITY_HEIGHT_IN, face_inspection_shares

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


def _sunlit_high_sun():
    """sunlit.yaml with the sun at theta_0 = 90 deg, beta = 80 deg: only the +z face can be lit (cos 60 < sin 80)."""
    scenario = load_scenario(SCENARIOS / "sunlit.yaml")
    scenario.sensor.sun_initial_angle_deg = 90.0
    scenario.sensor.sun_elevation_deg = 80.0
    return scenario


def _gated_run(scenario, steps: int = 24, elevation_deg: float = 45.0, radius_km: float = 0.06):
    """The fields the geometry figures read: an agent circling the target at ``elevation_deg``, each point
    measured where the model's hard gates pass (as the sensor flags it without dropout), prior blocks decaying."""
    model = plotting.MeasurementModel.from_scenario(scenario)
    times = scenario.time_step_s * np.arange(steps)
    azimuth = np.linspace(0.0, 2 * np.pi, steps, endpoint=False)
    elevation = np.deg2rad(elevation_deg)
    states = np.zeros((steps, 6))
    states[:, :3] = radius_km * np.column_stack(
        [np.cos(elevation) * np.cos(azimuth), np.cos(elevation) * np.sin(azimuth), np.full(steps, np.sin(elevation))]
    )
    visible = np.array([model.visible(state[:3], t) for state, t in zip(states, times)], dtype=float)
    visible[0] = 0.0
    a = model.num_points
    measured = np.maximum.accumulate(visible, axis=0)
    variances = np.where(measured > 0, 1e-7 * (1 + np.arange(steps))[:, None], 1.0)  # km^2; the prior where unseen
    covariance = np.einsum("ij,ab->ijab", variances, np.eye(3)).reshape(steps, 9 * a)
    rotations = np.array([model.target.rotation(t) for t in times]) if model.target.tumbling else None
    true_points = np.array([model.target.points_km(t) for t in times]).reshape(steps, 3 * a)
    return types.SimpleNamespace(
        scenario=scenario, times_s=times, states=states, visible=visible, covariance_km2=covariance,
        true_points_km=true_points, target_rotations=rotations, dense_positions_km=states[:, :3],
        sun_directions=model.sun_direction(times), points_km=model.target.body_points_km,
    )  # fmt: skip


def _faces_measured_by_hand(run) -> np.ndarray:
    """Independent of the Gates class: face n inspected at t_i iff a point on it, measured at t_i, has
    n . u_j > cos(theta_view) and n . s > cos(theta_sun) (both faces gates of sunlit.yaml); share over t_1..."""
    sensor = run.scenario.sensor
    points = run.points_km
    normals = np.vstack([np.eye(3), -np.eye(3)])
    half = 0.5 * sensor.cube_side_length_km
    inspected = np.zeros((len(run.times_s) - 1, 6), dtype=bool)
    for i in range(1, len(run.times_s)):
        sun = run.sun_directions[i]
        for n, normal in enumerate(normals):
            axis, sign = int(np.flatnonzero(normal)[0]), normal.sum()
            for j, point in enumerate(points):
                if not (np.isclose(point[axis], sign * half) and run.visible[i, j]):
                    continue
                sight = run.states[i, :3] - point
                sight /= np.linalg.norm(sight)
                emission = normal @ sight > np.cos(np.deg2rad(sensor.max_emission_angle_deg))
                lit = normal @ sun > np.cos(np.deg2rad(sensor.max_sun_incidence_deg))
                inspected[i - 1, n] |= emission and lit
    return inspected.mean(axis=0)


def test_geometry_shades_a_face_by_the_points_measured_through_it_and_an_unlit_face_at_0(tmp_path):
    run = _gated_run(_sunlit_high_sun())
    shares = plotting.plot_geometry(run, tmp_path / "geometry.png")
    np.testing.assert_array_equal(shares, _faces_measured_by_hand(run))
    # Only +z is lit: every other face shows 0, though its corners on +z were measured (through +z).
    assert shares[2] > 0.5 and np.all(shares[[0, 1, 3, 4, 5]] == 0)
    on_side_faces = run.visible[1:, :].max(axis=0)
    assert on_side_faces.sum() == 4  # the four +z corners, each also on two side faces
    np.testing.assert_array_equal(shares, face_inspection_shares(run))


def test_geometry_without_face_gates_credits_every_face_of_a_measured_point(tmp_path):
    run = _gated_run(load_scenario(SCENARIOS / "paper.yaml"), steps=6)
    np.testing.assert_array_equal(plotting.plot_geometry(run, tmp_path / "geometry.png"), np.ones(6))


def test_visibility_stays_readable_at_98_points(tmp_path):
    scenario = load_scenario(SCENARIOS / "camera.yaml")
    scenario.target.points, scenario.target.num_face_points = "face_points", 98
    run = _gated_run(scenario, steps=12, elevation_deg=5.0)
    drawn = plotting.plot_visibility(run, tmp_path / "visibility.png")
    np.testing.assert_array_equal(drawn, run.visible)
    width, height = Image.open(tmp_path / "visibility.png").size
    assert height <= MAX_VISIBILITY_HEIGHT_IN * DPI + 1 and width <= 9 * DPI + 1, (width, height)


def test_point_traces_at_98_points_draw_bands_name_the_worst_and_the_points_never_seen(tmp_path):
    scenario = load_scenario(SCENARIOS / "camera.yaml")
    scenario.target.points, scenario.target.num_face_points = "face_points", 98
    run = _gated_run(scenario, steps=12, elevation_deg=5.0)
    traces = np.trace(run.covariance_km2.reshape(12, -1, 3, 3), axis1=2, axis2=3)
    traces[-1] *= 1 + np.arange(98) / 98  # distinct final traces: the worst seen points are the highest indices
    run.covariance_km2 = np.einsum("ij,ab->ijab", traces / 3, np.eye(3)).reshape(12, -1)
    summary = plotting.plot_point_traces(run, tmp_path / "point_traces.png")
    never = np.flatnonzero(run.visible.max(axis=0) == 0)
    seen = np.setdiff1d(np.arange(98), never)
    assert 0 < never.size < 98 and summary["never_seen"] == never.tolist() and summary["lines"] is None
    assert summary["worst"] == seen[np.argsort(traces[-1, seen])[::-1][:5]].tolist()
    np.testing.assert_allclose(summary["percentiles"][90], np.percentile(traces[:, seen], 90, axis=1))
    # At 8 points, one line each.
    corners = plotting.plot_point_traces(_gated_run(_sunlit_high_sun(), steps=6), tmp_path / "corners.png")
    assert corners["lines"] == list(range(8)) and corners["never_seen"] == [0, 2, 4, 6]  # the -z corners


def test_covariance_ellipsoids_sit_at_the_points_at_t_i_and_unseen_priors_do_not_set_the_scale(tmp_path):
    scenario = load_scenario(SCENARIOS / "tumbling.yaml")
    run = _gated_run(scenario, steps=20, elevation_deg=5.0)
    assert np.any(run.visible.max(axis=0) == 0)  # points unseen all run: 1 km^2 prior blocks
    panels = plotting.plot_covariance_ellipsoids(run, tmp_path / "covariance_ellipsoids.png")
    d = scenario.sensor.cube_side_length_km
    for panel in panels:
        i = panel["index"]
        rotation = run.target_rotations[i]
        np.testing.assert_allclose(panel["centres_km"], run.points_km @ rotation.T, atol=1e-15)
        np.testing.assert_allclose(panel["corners_km"], cube_corner_points(d) @ rotation.T, atol=1e-15)
        if panel["measured"].any():
            # The measured points' sigma (sqrt of 1e-7 (1 + i) km^2) and the cube set the scale, not 1 km.
            assert panel["extent_km"] <= 0.5 * np.sqrt(3) * d + np.sqrt(1e-7 * (1 + i)) + 1e-12
    assert panels[-1]["index"] == 19 and not np.allclose(run.target_rotations[19], np.eye(3))


def test_measurement_variance_draws_the_scenarios_noise_at_r_min(tmp_path):
    # range_bearing at rho = r_min along x: sigma_r^2 = zeta_r rho^2 + eps once, sigma_c^2 = zeta_c rho^2 + eps twice,
    # averaged over the corners (rho within d of r_min); the isotropic eq. 16 would give 3.5e-8 km^2.
    run = _gated_run(load_scenario(SCENARIOS / "camera.yaml"), steps=4)
    model = plotting.MeasurementModel.from_scenario(run.scenario)
    run.measurement_variance_km2 = np.full(4, 1e-6)
    run.noise_covariance_km2 = model.noise_covariance(run.states[:, :3], model.target.points_km(0.0)).reshape(4, -1)
    floor = plotting.plot_measurement_variance(run, tmp_path / "measurement_variance.png")
    rho2 = 0.05**2
    np.testing.assert_allclose(floor, (1e-3 * rho2 + 1e-8 + 2 * (1e-5 * rho2 + 1e-8)) / 3, rtol=0.05)
