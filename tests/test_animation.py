"""The Meshcat animation of a run: its data, its offline page, and the page in a real browser."""

import base64
import dataclasses
import os
import re
import shutil
import subprocess
from pathlib import Path

import inspection_diagram
import matplotlib
import numpy as np
import pytest
from PIL import Image
from pydrake.geometry import Meshcat, MeshcatParams

import drake_inspect.viz.animation as animation_module
from drake_inspect.cli.runner import INSPECTION_MISSED_EXIT_CODE
from drake_inspect.scenario import Scenario, load_scenario
from drake_inspect.viz.animation import animation_html, scene_legend_lines, step_updates, write_animation_html
from drake_inspect.viz.scene import AnimationParams, InspectionScene, SceneGeometry

#: .ci/run sets this: there, a missing browser fails the browser test instead of skipping it.
REQUIRE_BROWSER = "DRAKE_INSPECT_REQUIRE_BROWSER"
_BROWSERS = ("chromium-headless-shell", "chromium", "chromium-browser", "google-chrome", "headless_shell")
_BROWSER_PATHS = ("/usr/bin/chromium", "/usr/lib/chromium/chromium", "/usr/bin/chromium-headless-shell")
SCENARIOS = sorted((Path(inspection_diagram.__file__).parent / "scenarios").glob("*.yaml"))


@pytest.fixture(scope="module")
def run():
    return inspection_diagram.simulate(Scenario(), duration_s=300.0)


@pytest.fixture(scope="module")
def page(run, tmp_path_factory):
    return write_animation_html(run, tmp_path_factory.mktemp("animation") / "animation.html")


def _embedded_commands(text: str) -> bytes:
    """The page's Meshcat commands: base64 msgpack in data: URLs, decoded and joined."""
    payloads = re.findall(r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]+)"\)', text)
    assert payloads, "the page embeds no Meshcat commands"
    return b"".join(base64.b64decode(payload) for payload in payloads)


def test_planned_states_are_the_plan_made_at_each_step(run):
    N = run.scenario.mpc.horizon_steps
    assert run.planned_states.shape == (len(run.times_s), N + 1, 6)
    # alpha_0 of step i's plan is x(t_i) (not x(t_{i-1})), and the plan's next sample is where the
    # agent is at t_{i+1}: the exact ZOH model, integrated to 1e-10.
    np.testing.assert_allclose(run.planned_states[:, 0], run.states, atol=1e-12)
    np.testing.assert_allclose(run.planned_states[:-1, 1, :3], run.states[1:, :3], atol=1e-8)


def test_plans_start_where_the_controller_believes_the_agent_is():
    scenario = load_scenario(Path(inspection_diagram.__file__).parent / "scenarios" / "faults_navigation.yaml")
    run = inspection_diagram.simulate(scenario, duration_s=3 * scenario.time_step_s)
    np.testing.assert_allclose(run.planned_states[:, 0], run.navigation_states, atol=1e-12)
    assert np.abs(run.navigation_states - run.states).max() > 1e-4  # 1 m errors: the two differ


def test_the_horizon_is_drawn_along_the_plans_own_trajectory(run):
    scene = InspectionScene.from_run(run)
    N = run.scenario.mpc.horizon_steps
    per_step = 10  # points drawn per dt
    assert scene.planned_positions_km.shape == (len(run.times_s), N * per_step + 1, 3)
    # Through every planned sample alpha_k (the ZOH model is exact), curving between them.
    np.testing.assert_allclose(scene.planned_positions_km[:, ::per_step], run.planned_states[:, :, :3], atol=1e-9)
    chord_midpoints = 0.5 * (run.planned_states[:, :-1, :3] + run.planned_states[:, 1:, :3])
    assert np.abs(scene.planned_positions_km[:, per_step // 2 :: per_step] - chord_midpoints).max() > 1e-3


def test_scene_from_run_and_agent_between_samples(run):
    scene = InspectionScene.from_run(run)
    scene.validate()
    np.testing.assert_allclose(scene.agent_position_km(run.times_s), run.states[:, :3], atol=1e-12)
    arc = scene.arc_km(2)
    np.testing.assert_allclose(arc[0], run.states[2, :3], atol=1e-12)
    np.testing.assert_allclose(arc[-1], run.states[3, :3], atol=1e-8)
    geometry = scene.geometry
    a = len(run.points_km)
    mpc = run.scenario.mpc
    assert geometry.trace_range_km2 == pytest.approx((mpc.terminal_covariance_trace_km2 / (10 * a), 3.0))


def test_ellipsoids_colours_and_attitude_of_one_step():
    geometry = SceneGeometry(
        points_km=np.array([[0.0005, 0.0, 0.0]]),
        cube_side_length_km=0.001,
        min_distance_km=0.05,
        max_terminal_distance_km=1.5,
        trace_range_km2=(1e-6, 1e-2),
    )
    # The one point's ellipsoid is capped at half the cube's side drawn x2: 1 m; sigma x 0.1 stays below.
    params = AnimationParams(ellipsoid_scale=0.1, target_scale=2.0)
    # Principal variances 1e-6, 4e-6, 9e-6 km^2 along z, x, y: sigma = 1, 2, 3 m.
    block = np.diag([4e-6, 9e-6, 1e-6])
    quarter_turn = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # +x -> +y
    true_km = np.array([[0.0, 0.0005, 0.0]])
    estimate_km = np.array([[0.0001, 0.0005, -0.0002]])
    updates = {
        (u.path, u.property): u.value
        for u in step_updates(geometry, params, block.ravel(), quarter_turn, true_km, estimate_km, None)
    }
    np.testing.assert_allclose(updates[("/drake/ellipsoids/0/axes", "scale")], [0.1, 0.2, 0.3])
    magnified = step_updates(geometry, dataclasses.replace(params, ellipsoid_scale=1.5), block.ravel(), quarter_turn,
                             true_km, estimate_km, None)  # fmt: skip
    scales = {u.path: u.value for u in magnified if u.property == "scale"}
    np.testing.assert_allclose(scales["/drake/ellipsoids/0/axes"], [1.0, 1.0, 1.0])  # 1.5, 3, 4.5 m capped
    ellipsoid = updates[("/drake/ellipsoids/0", "transform")]
    axes = ellipsoid.rotation().matrix()
    np.testing.assert_allclose(np.abs(axes), np.abs(np.eye(3)[:, [2, 0, 1]]), atol=1e-12)
    assert np.linalg.det(axes) == pytest.approx(1.0)
    # Marker at the truth, ellipsoid about the estimate, both target_scale times farther out, in metres.
    np.testing.assert_allclose(updates[("/drake/points/0", "transform")].translation(), [0.0, 1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(ellipsoid.translation(), [0.2, 1.0, -0.4], atol=1e-12)
    np.testing.assert_allclose(updates[("/drake/target", "transform")].rotation().matrix(), quarter_turn)
    # tr = 1.4e-5 km^2 is log-way (log10 1.4e-5 + 6) / 4 up the scale.
    where = (np.log10(1.4e-5) + 6.0) / 4.0
    np.testing.assert_allclose(
        updates[("/drake/points/0/<object>", "color")], matplotlib.colormaps["viridis"](where), atol=1e-12
    )
    low, high = geometry.trace_rgba(np.array([1e-9, 1.0]))
    np.testing.assert_allclose(low, matplotlib.colormaps["viridis"](0.0))
    np.testing.assert_allclose(high, matplotlib.colormaps["viridis"](1.0))


def test_ellipsoids_at_the_start_leave_the_cube_in_sight(run):
    """Table 1's prior (1 km) drawn x10 would bury the cube; capped at half the distance between the corners
    (0.5 m), no two ellipsoids overlap and the centre of every face lies outside all of them."""
    scene = InspectionScene.from_run(run)
    params = AnimationParams()
    updates = step_updates(
        scene.geometry, params, scene.covariance_km2[0], scene.rotation(0), scene.points_km(0), scene.estimate_km(0),
        None,
    )  # fmt: skip
    by_path = {(u.path, u.property): u.value for u in updates}
    faces_m = 500.0 * np.vstack([np.eye(3), -np.eye(3)])
    for j in range(8):
        semi_axes = np.array(by_path[(f"/drake/ellipsoids/{j}/axes", "scale")])
        np.testing.assert_allclose(semi_axes, 0.5)  # every axis capped: the prior's sigma x 10 is 10 km
        pose = by_path[(f"/drake/ellipsoids/{j}", "transform")]
        local = (faces_m - pose.translation()) @ pose.rotation().matrix()
        assert np.all(np.sum((local / semi_axes) ** 2, axis=1) > 1.9), j  # (0.707 / 0.5)^2 = 2
    assert "each semi-axis at most 0.5 m" in " ".join(scene_legend_lines(scene, params))


def test_page_is_self_contained_and_carries_the_animation(run, page):
    text = page.read_text(encoding="utf-8")
    size = page.stat().st_size
    assert 1e6 < size < 8e6, f"page size {size} bytes"
    # Nothing is loaded from a server: no external script, stylesheet, image or fetch.
    for pattern in (r"""src\s*=\s*["']?(?!data:)[a-z]+://""", r"""<link[^>]+href\s*=\s*["']?https?://""",
                    r"""fetch\(\s*["'](?!data:)""", r"""url\(\s*["']?https?://""", r"""@import\s"""):  # fmt: skip
        assert not re.search(pattern, text), pattern
    assert "MeshCat.Viewer" in text and "<script src" not in text.replace(" ", "")
    commands = _embedded_commands(text)
    assert b"set_animation" in commands
    M = len(run.times_s)
    for i in range(M):
        assert f"/drake/horizon/{i}".encode() in commands and f"/drake/path/{i}".encode() in commands
    assert f"/drake/horizon/{M}".encode() not in commands
    assert b"material.color" in commands and b"scale" in commands
    # Every point is seen at every step but t_0 (the prior absorbed nothing); there is no sun.
    assert b"/drake/sight/0" not in commands
    assert all(f"/drake/sight/{i}".encode() in commands for i in range(1, M))
    assert b"/drake/sun" not in commands
    assert "true size" in text and "magnified x10" in text and "simulation time / 180" in text


def test_lines_of_sight_only_at_the_samples_absorbed():
    scenario = load_scenario(Path(inspection_diagram.__file__).parent / "scenarios" / "faults_dropout.yaml")
    run = inspection_diagram.simulate(scenario, duration_s=12 * scenario.time_step_s)
    seen = run.visible.max(axis=1) > 0
    assert 2 <= seen.sum() <= 9  # dropout at 0.5 over 11 samples: some lost, some absorbed
    commands = _embedded_commands(animation_html(InspectionScene.from_run(run)))
    drawn = [f"/drake/sight/{i}".encode() in commands for i in range(len(run.times_s))]
    np.testing.assert_array_equal(drawn, seen)


def test_sun_and_lines_of_sight_are_drawn_where_the_data_has_them(run):
    scene = InspectionScene.from_run(run)
    M, a = len(run.times_s), len(run.points_km)
    angles = 2 * np.pi * run.times_s / run.scenario.plant.orbital_period_s
    scene.sun_directions = np.column_stack([np.cos(angles), -np.sin(angles), np.zeros(M)])
    scene.points_seen = np.zeros((M, a), dtype=bool)
    scene.points_seen[1, [0, 3]] = True
    commands = _embedded_commands(animation_html(scene))
    assert b"/drake/sun" in commands
    assert b"/drake/sight/1" in commands and b"/drake/sight/0" not in commands and b"/drake/sight/2" not in commands


#: Three steps of 98 points' full-block solves take ~10-20 s: that scenario's case is slow.
_ANIMATED = [
    pytest.param(path, marks=pytest.mark.slow) if path.stem == "camera_faces_98" else path for path in SCENARIOS
]


@pytest.mark.parametrize("path", _ANIMATED, ids=[path.stem for path in SCENARIOS])
def test_every_scenario_animates(path):
    scenario = load_scenario(path)
    run = inspection_diagram.simulate(scenario, duration_s=3 * scenario.time_step_s)
    commands = _embedded_commands(animation_html(InspectionScene.from_run(run)))
    assert b"set_animation" in commands and b"/drake/horizon/2" in commands


def test_bad_scene_and_parameters_are_named():
    scene = InspectionScene.from_run(inspection_diagram.simulate(Scenario(), duration_s=120.0))
    scene.sun_directions = np.zeros((5, 3))
    with pytest.raises(ValueError, match=r"sun_directions must have shape \(2, 3\)"):
        scene.validate()
    with pytest.raises(ValueError, match="animation.time_scale must be > 0"):
        AnimationParams(time_scale=0.0).validate()
    assert inspection_diagram.main(["--duration", "60", "--no-plots", "--meshcat", "--ellipsoid-scale", "-1"]) == 2


def test_live_scene_draws_the_run_and_changes_no_data(run):
    params = MeshcatParams()
    params.port = 0
    meshcat = Meshcat(params)
    live = inspection_diagram.simulate(Scenario(), duration_s=300.0, meshcat=meshcat)
    np.testing.assert_array_equal(live.states, run.states)
    np.testing.assert_array_equal(live.planned_states, run.planned_states)
    for path in ("/drake/target/cube", "/drake/keep_out", "/drake/agent", "/drake/horizon/live", "/drake/points/7",
                 "/drake/ellipsoids/7", "/drake/sight/live"):  # fmt: skip
        assert meshcat.HasPath(path), path
    # One arc per step flown, the last one ending at t_f by the final forced publish.
    assert all(meshcat.HasPath(f"/drake/path/{i}") for i in range(len(run.times_s)))
    assert not meshcat.HasPath(f"/drake/path/{len(run.times_s)}")


def test_cli_writes_the_page_and_serves_the_run_live(tmp_path, capsys):
    argv = ["--duration", "120", "--no-plots", "--meshcat", "--meshcat-live", "--output-dir", str(tmp_path)]
    # stdin is no terminal here: no wait for Enter.  Two minutes do not finish the inspection: exit 5.
    assert inspection_diagram.main(argv) == INSPECTION_MISSED_EXIT_CODE
    assert (tmp_path / "animation.html").stat().st_size > 1e6
    out = capsys.readouterr().out
    assert re.search(r"drawn live at http://\S+:\d+", out) and re.search(r"replays at http://\S+:\d+", out)
    assert "simulation time / 180" in out


def test_page_and_live_replay_share_one_scene_and_one_recording(tmp_path, capsys, monkeypatch):
    from_run = InspectionScene.from_run.__func__
    record = animation_module.record_animation
    scenes, recordings = [], []

    def counted_from_run(cls, run):
        scenes.append(from_run(cls, run))
        return scenes[-1]

    def counted_record(meshcat, scene, params=None):
        recordings.append(meshcat)
        return record(meshcat, scene, params)

    monkeypatch.setattr(InspectionScene, "from_run", classmethod(counted_from_run))
    monkeypatch.setattr(animation_module, "record_animation", counted_record)
    monkeypatch.setattr(inspection_diagram, "record_animation", counted_record)
    argv = ["--duration", "120", "--no-plots", "--meshcat", "--meshcat-live", "--output-dir", str(tmp_path)]
    assert inspection_diagram.main(argv) == INSPECTION_MISSED_EXIT_CODE
    assert len(scenes) == 1 and len(recordings) == 1
    assert "replays at" in capsys.readouterr().out
    # The page, taken from the live Meshcat, is the offline page of that scene (object uuids aside).
    uuid = rb"[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}"
    written = _embedded_commands((tmp_path / "animation.html").read_text(encoding="utf-8"))
    offline = _embedded_commands(animation_html(scenes[0]))
    assert re.sub(uuid, b"uuid", written) == re.sub(uuid, b"uuid", offline)


def test_cli_says_why_when_meshcat_is_disabled(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("DRAKE_ALLOW_NETWORK", "none")
    argv = ["--duration", "60", "--no-plots", "--meshcat", "--output-dir", str(tmp_path)]
    assert inspection_diagram.main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith("error: --meshcat: cannot record the animation") and "DRAKE_ALLOW_NETWORK" in err
    assert (tmp_path / "trajectory.csv").is_file()  # the run's data is written first


def _find_browser() -> str | None:
    for name in _BROWSERS:
        if found := shutil.which(name):
            return found
    return next((path for path in _BROWSER_PATHS if os.access(path, os.X_OK)), None)


def _screenshot(
    browser: str, page: Path, png: Path, virtual_time_ms: int, profile: Path, fragment: str = ""
) -> tuple[np.ndarray, float]:
    """The page after ``virtual_time_ms`` of (virtual) time: its pixels and the simulation time it reads out, s."""
    command = [
        browser,
        "--headless",
        "--disable-gpu-sandbox",
        "--use-angle=swiftshader",
        "--enable-unsafe-swiftshader",
        # No network: every host name fails to resolve and no proxy is asked.
        "--host-resolver-rules=MAP * ~NOTFOUND",
        "--no-proxy-server",
        "--disable-background-networking",
        "--enable-logging=stderr",  # the page's console messages, to catch its script errors
        f"--user-data-dir={profile}",
        "--window-size=800,600",
        f"--virtual-time-budget={virtual_time_ms}",
        # Every compositor stage runs before a frame is drawn, so the screenshot shows the frame at the
        # virtual time, not a stale one from a loaded machine (a second pytest worker, say).
        "--run-all-compositor-stages-before-draw",
        f"--screenshot={png}",
        "--dump-dom",
        page.resolve().as_uri() + fragment,
    ]
    if hasattr(os, "geteuid") and os.geteuid() == 0:
        command.insert(1, "--no-sandbox")  # Chromium refuses to run as root inside its sandbox
    result = subprocess.run(command, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0 and png.is_file(), result.stderr[-2000:]
    console = [line for line in result.stderr.splitlines() if ":CONSOLE" in line]
    assert not [line for line in console if "Uncaught" in line or "Error" in line], console
    readout = re.search(r'id="drake-inspect-time"[^>]*>simulation time t = (\d+) s of (\d+) s<', result.stdout)
    assert readout is not None, "the page has no simulation-time readout"
    return np.asarray(Image.open(png).convert("RGB")).astype(int), float(readout.group(1))


@pytest.mark.slow  # Chromium's start and two screenshots: about 30 s
def test_page_plays_offline_in_a_real_browser(run, tmp_path):
    browser = _find_browser()
    if browser is None:
        reason = f"no Chromium found (looked for {', '.join(_BROWSERS)} and {', '.join(_BROWSER_PATHS)})"
        if os.environ.get(REQUIRE_BROWSER):
            pytest.fail(f"{reason}, and {REQUIRE_BROWSER} is set")
        pytest.skip(reason)
    # A target drawn x20 and true-size ellipsoids, so that the cube fills enough pixels to be found;
    # 300 s at 60 s per second play in 5 s.  (Budgets under a second can take Chromium longer.)
    params = AnimationParams(time_scale=60.0, target_scale=20.0, ellipsoid_scale=1.0, camera_distance_km=0.15)
    page = write_animation_html(run, tmp_path / "animation.html", params)
    # Meshcat's animator advances by frames drawn, which a loaded machine draws few of: the page plays on load
    # (its readout past t = 0 after 3 s of virtual time), and the last frame is asked for by time (#t= opens
    # the page paused there).  The readout is the animator's time x time_scale, to the whole second shown.
    # A loaded machine can draw no frame at all within the budget (measured once in CI: the readout at t = 0),
    # so the page gets three fresh starts to show that it plays; one that never plays fails all three.
    for attempt in range(3):
        first, first_time_s = _screenshot(browser, page, tmp_path / "played.png", 3000, tmp_path / f"profile{attempt}")
        if first_time_s > 0:
            break
    last, last_time_s = _screenshot(browser, page, tmp_path / "end.png", 3000, tmp_path / "profile", "#t=300")
    assert 0 < first_time_s < 300.0, "the page did not play on load"
    assert last_time_s == 300.0
    for image in (first, last):
        assert image.shape == (600, 800, 3)
        assert image.std() > 10 and len(np.unique(image.reshape(-1, 3), axis=0)) > 200, "blank canvas"
        scene = image[200:, :]  # below the legend
        r, g, b = scene[..., 0], scene[..., 1], scene[..., 2]
        # Lit faces keep their hue: the keep-out sphere is dark red (no green), the cube orange
        # (green a quarter to three quarters of red; the red LVLH axis has as much blue as green).
        keep_out = (r > 20) & (g < 0.12 * r) & (b < 0.2 * r)
        target = (r > 60) & (g > 0.25 * r) & (g < 0.75 * r) & (b < 0.15 * r)
        assert keep_out.mean() > 0.03, f"keep-out sphere's red on {keep_out.mean():.1%} of the pixels"
        assert target.sum() > 300, f"target's orange on {target.sum()} pixels"
    # The animation played: the agent, its path and the horizon moved between the first frames and the end.
    assert (np.abs(first - last).sum(axis=-1) > 30).sum() > 200
