"""The package's shape: layers that go one way, no import circle, small modules, the public names."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

import drake_inspect

PACKAGE = Path(drake_inspect.__file__).resolve().parent
#: Lowest first.  A module imports only from its own layer or lower ones; __init__.py loads lazily.
LAYERS = (
    (
        "drake_inspect.validation",
        "drake_inspect.sampling",
        "drake_inspect.interrupts",
        "drake_inspect.files",
        "drake_inspect.formatting",
    ),
    ("drake_inspect.dynamics",),
    ("drake_inspect.sensing",),
    ("drake_inspect.estimation",),
    ("drake_inspect.mpc",),
    ("drake_inspect.systems",),
    ("drake_inspect.scenario", "drake_inspect.dispersion"),
    ("drake_inspect.sim",),
    ("drake_inspect.studies",),
    ("drake_inspect.viz",),
    ("drake_inspect.cli",),
)
#: Every name the package exported before its layout changed: they stay importable from drake_inspect.
PUBLIC_NAMES = (
    "AddInspectionLoop AnimationParams BuildInspectionDiagram ClosedLoopRun ConstraintCheck CovarianceEstimator "
    "DispersionParams EstimatorParams FaultParams HcwPlant HcwPlantParams HcwPlant_ HorizonCovariance "
    "InspectionLoop InspectionMpcController InspectionMpcProgram InspectionScene LiveInspectionScene "
    "MeasurementModel NOISE_MODELS MpcParams MpcPlan MpcSolution NavigationError PlanSource PredictionBound "
    "SafetyRows Scenario SceneGeometry SensorParams Smoothing SolverStatus Target TargetParams TargetPointSensor "
    "clohessy_wiltshire_stm "
    "covariance_channels cube_corner_points cube_face_points discretize_hcw hcw_continuous_matrices "
    "load_scenario natural_motion_circumnavigation record_animation run_closed_loop propagate_blocks "
    "safety_rows solve_literal_transcription write_animation_html"
).split()
MAX_MODULE_LINES = 500


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _is_type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _imports(path: Path) -> set[str]:
    """The drake_inspect modules ``path`` imports at run time (anywhere, functions included; not TYPE_CHECKING)."""
    tree = ast.parse(path.read_text())
    skipped = {id(child) for node in ast.walk(tree) if isinstance(node, ast.If) and _is_type_checking(node)
               for child in ast.walk(node)}  # fmt: skip
    found = set()
    for node in ast.walk(tree):
        if id(node) in skipped:
            continue
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names if alias.name.startswith("drake_inspect")}
        elif isinstance(node, ast.ImportFrom):
            assert node.level == 0, f"{path}: relative import (the house style is absolute imports)"
            if node.module and node.module.startswith("drake_inspect"):
                # "from package import module" imports that module; "from module import name", the module.
                found |= {f"{node.module}.{alias.name}" for alias in node.names} | {node.module}
    return found


def _graph() -> dict[str, set[str]]:
    modules = {_module_name(path): path for path in PACKAGE.rglob("*.py")}
    graph = {}
    for name, path in modules.items():
        # "from package import module" names a module too; either way the edge is to a module of the package.
        graph[name] = {target for target in _imports(path) if target in modules and target != name}
    return graph


def _layer(module: str) -> int:
    for rank, prefixes in enumerate(LAYERS):
        if any(module == prefix or module.startswith(prefix + ".") for prefix in prefixes):
            return rank
    raise AssertionError(f"{module} belongs to no layer: add it to LAYERS")


def test_every_import_goes_down_or_stays_in_its_layer():
    upward = [
        f"{module} (layer {_layer(module)}) imports {target} (layer {_layer(target)})"
        for module, targets in _graph().items()
        if module != "drake_inspect"
        for target in targets
        if _layer(target) > _layer(module)
    ]
    assert not upward, "\n".join(upward)


def _circles(graph: dict[str, set[str]]) -> list[str]:
    """Every circle a depth-first walk of ``graph`` closes, as "a -> b -> a"."""
    state, stack, circles = {}, [], []

    def visit(module):
        state[module] = "open"
        stack.append(module)
        for target in sorted(graph.get(module, ())):
            if state.get(target) == "open":
                circles.append(" -> ".join(stack[stack.index(target) :] + [target]))
            elif target not in state:
                visit(target)
        stack.pop()
        state[module] = "done"

    for module in sorted(graph):
        if module not in state:
            visit(module)
    return circles


def test_no_import_circle():
    graph = _graph()
    # drake_inspect/__init__.py is lazy: it imports nothing until a name is asked for.
    del graph["drake_inspect"]
    assert not _circles(graph), "\n".join(_circles(graph))


def test_the_checks_find_a_circle_and_an_upward_import(tmp_path):
    assert _circles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == ["a -> b -> c -> a"]
    assert _circles({"a": {"b"}, "b": set()}) == []
    # A kernel that imports a viewer: found by the walker (a TYPE_CHECKING import is not) and ranked upward.
    path = tmp_path / "bad.py"
    path.write_text(
        "from drake_inspect.viz.plots import write_figures\nif TYPE_CHECKING:\n    import drake_inspect.cli\n"
    )
    assert "drake_inspect.viz.plots" in _imports(path) and "drake_inspect.cli" not in _imports(path)
    assert _layer("drake_inspect.viz.plots") > _layer("drake_inspect.dynamics.zoh")


@pytest.mark.parametrize("path", sorted(PACKAGE.rglob("*.py")), ids=lambda p: str(p.relative_to(PACKAGE)))
def test_no_module_is_over_500_lines(path):
    assert len(path.read_text().splitlines()) <= MAX_MODULE_LINES


def test_every_public_name_is_importable_from_the_package():
    for name in PUBLIC_NAMES:
        assert getattr(drake_inspect, name) is not None, name
    assert set(PUBLIC_NAMES) <= set(drake_inspect.__all__) <= set(dir(drake_inspect))
    with pytest.raises(AttributeError, match="no attribute 'plotting'"):
        drake_inspect.plotting  # noqa: B018


def test_reading_a_scenario_imports_neither_the_program_nor_a_solver_nor_a_viewer():
    # (Drake's own pydrake.systems.analysis imports pydrake.solvers; the project's NLP modules stay out.)
    code = (
        "import sys; from drake_inspect.scenario import load_scenario; load_scenario('sims/scenarios/camera.yaml'); "
        "heavy = [m for m in sys.modules if m.startswith(('drake_inspect.mpc.program', 'drake_inspect.mpc.prediction', "
        "'drake_inspect.mpc.solvers.snopt', 'drake_inspect.mpc.solvers.ipopt', 'drake_inspect.viz', 'matplotlib'))]; "
        "print(heavy); assert not heavy"
    )
    subprocess.run([sys.executable, "-c", code], check=True, cwd=PACKAGE.parent, capture_output=True, text=True)
