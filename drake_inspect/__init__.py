"""Information-aware MPC for spacecraft inspection, as reusable Drake systems.

Every public name is importable from here (``from drake_inspect import AddInspectionLoop``).  The names
load on first use, so ``import drake_inspect.scenario`` (reading a scenario file) does not import the
MPC program, the solvers or the viewers.  Where each name lives shows the architecture:

* ``dynamics``: HCW matrices, the one ZOH propagator, the plant section, the orbit kernels and ephemeris;
* ``sensing``: the target, the noise models, the gates, the sun and Earth's shadow, the MeasurementModel;
* ``estimation``: the Kalman kernels;
* ``mpc``: parameters, the program, the independent check, the safety policy, the certificate, the solvers,
  the literal;
* ``systems``: the Drake systems (the HCW and orbital plants, sensor, estimator, faults, controller);
* ``sim``: the diagram, its simulation and outputs;
* ``studies``: sweeps, the feasibility mesh, the Monte Carlo;
* ``viz``: figures and the Meshcat animation.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

#: Public name -> the module that defines it.
_EXPORTS = {
    "AddInspectionLoop": "drake_inspect.sim.diagram",
    "AnimationParams": "drake_inspect.viz.scene",
    "BuildInspectionDiagram": "drake_inspect.sim.diagram",
    "Certificate": "drake_inspect.mpc.certificate",
    "ClosedLoopRun": "drake_inspect.sim.closed_loop",
    "ConstraintCheck": "drake_inspect.mpc.check",
    "CovarianceEstimator": "drake_inspect.systems.covariance_estimator",
    "DispersionParams": "drake_inspect.dispersion",
    "EstimatorParams": "drake_inspect.estimation.params",
    "FaultParams": "drake_inspect.systems.faults",
    "HcwPlant": "drake_inspect.systems.hcw_plant",
    "HcwPlantParams": "drake_inspect.dynamics.hcw",
    "HcwPlant_": "drake_inspect.systems.hcw_plant",
    "HorizonCovariance": "drake_inspect.mpc.horizon",
    "InspectionLoop": "drake_inspect.sim.diagram",
    "InspectionMpcController": "drake_inspect.systems.mpc_controller",
    "InspectionMpcProgram": "drake_inspect.mpc.program",
    "InspectionScene": "drake_inspect.viz.scene",
    "LiveInspectionScene": "drake_inspect.viz.meshcat_live",
    "MeasurementModel": "drake_inspect.sensing.model",
    "MpcParams": "drake_inspect.mpc.params",
    "MpcPlan": "drake_inspect.mpc.solution",
    "MpcSolution": "drake_inspect.mpc.solution",
    "NOISE_MODELS": "drake_inspect.sensing.noise",
    "NaturalMotionTerminalSet": "drake_inspect.mpc.terminal_set",
    "NavigationError": "drake_inspect.systems.faults",
    "OrbitalPlant": "drake_inspect.systems.orbital_plant",
    "PlanSource": "drake_inspect.mpc.safety",
    "PlantParams": "drake_inspect.dynamics.params",
    "PredictionBound": "drake_inspect.studies.prediction_bound",
    "SafetyRows": "drake_inspect.mpc.keep_out",
    "Scenario": "drake_inspect.scenario",
    "SceneGeometry": "drake_inspect.viz.scene",
    "SensorParams": "drake_inspect.sensing.params",
    "Smoothing": "drake_inspect.sensing.gates",
    "SolverStatus": "drake_inspect.mpc.solution",
    "Sunlight": "drake_inspect.sensing.sunlight",
    "Target": "drake_inspect.sensing.target",
    "TargetEphemeris": "drake_inspect.dynamics.ephemeris",
    "TargetParams": "drake_inspect.sensing.target",
    "TargetPointSensor": "drake_inspect.systems.target_sensor",
    "clohessy_wiltshire_stm": "drake_inspect.dynamics.hcw",
    "configure_integrator": "drake_inspect.systems.integrator",
    "covariance_channels": "drake_inspect.mpc.channels",
    "cube_corner_points": "drake_inspect.sensing.target",
    "cube_face_points": "drake_inspect.sensing.target",
    "discretize_hcw": "drake_inspect.dynamics.hcw",
    "hcw_continuous_matrices": "drake_inspect.dynamics.hcw",
    "load_scenario": "drake_inspect.scenario",
    "natural_motion_circumnavigation": "drake_inspect.dynamics.hcw",
    "propagate_blocks": "drake_inspect.mpc.reference",
    "record_animation": "drake_inspect.viz.animation",
    "run_closed_loop": "drake_inspect.sim.closed_loop",
    "safety_rows": "drake_inspect.mpc.keep_out",
    "solve_literal_transcription": "drake_inspect.mpc.literal",
    "write_animation_html": "drake_inspect.viz.animation",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'drake_inspect' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # later lookups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))


if TYPE_CHECKING:  # for type checkers and IDEs: the same names, eagerly
    from drake_inspect.dispersion import DispersionParams
    from drake_inspect.dynamics.ephemeris import TargetEphemeris
    from drake_inspect.dynamics.hcw import (
        HcwPlantParams,
        clohessy_wiltshire_stm,
        discretize_hcw,
        hcw_continuous_matrices,
        natural_motion_circumnavigation,
    )
    from drake_inspect.dynamics.params import PlantParams
    from drake_inspect.estimation.params import EstimatorParams
    from drake_inspect.mpc.certificate import Certificate
    from drake_inspect.mpc.channels import covariance_channels
    from drake_inspect.mpc.check import ConstraintCheck
    from drake_inspect.mpc.horizon import HorizonCovariance
    from drake_inspect.mpc.keep_out import SafetyRows, safety_rows
    from drake_inspect.mpc.literal import solve_literal_transcription
    from drake_inspect.mpc.params import MpcParams
    from drake_inspect.mpc.program import InspectionMpcProgram
    from drake_inspect.mpc.reference import propagate_blocks
    from drake_inspect.mpc.safety import PlanSource
    from drake_inspect.mpc.solution import MpcPlan, MpcSolution, SolverStatus
    from drake_inspect.mpc.terminal_set import NaturalMotionTerminalSet
    from drake_inspect.scenario import Scenario, load_scenario
    from drake_inspect.sensing.model import MeasurementModel
    from drake_inspect.sensing.noise import NOISE_MODELS
    from drake_inspect.sensing.params import SensorParams
    from drake_inspect.sensing.sunlight import Sunlight
    from drake_inspect.sensing.target import Target, TargetParams, cube_corner_points, cube_face_points
    from drake_inspect.sim.closed_loop import ClosedLoopRun, run_closed_loop
    from drake_inspect.sim.diagram import AddInspectionLoop, BuildInspectionDiagram, InspectionLoop
    from drake_inspect.systems.covariance_estimator import CovarianceEstimator
    from drake_inspect.systems.faults import FaultParams, NavigationError
    from drake_inspect.systems.hcw_plant import HcwPlant, HcwPlant_
    from drake_inspect.systems.integrator import configure_integrator
    from drake_inspect.systems.mpc_controller import InspectionMpcController
    from drake_inspect.systems.orbital_plant import OrbitalPlant
    from drake_inspect.systems.target_sensor import TargetPointSensor
    from drake_inspect.viz.animation import record_animation, write_animation_html
    from drake_inspect.viz.meshcat_live import LiveInspectionScene
    from drake_inspect.viz.scene import AnimationParams, InspectionScene, SceneGeometry
