"""Information-aware MPC for spacecraft inspection, as reusable Drake systems."""

from drake_inspect.animation import (
    AnimationParams,
    InspectionScene,
    SceneGeometry,
    record_animation,
    write_animation_html,
)
from drake_inspect.closed_loop import ClosedLoopRun, run_closed_loop
from drake_inspect.covariance_estimator import CovarianceEstimator, EstimatorParams
from drake_inspect.dispersion import DispersionParams
from drake_inspect.faults import FaultParams, NavigationError
from drake_inspect.full_block import propagate_blocks
from drake_inspect.hcw_plant import (
    HcwPlant,
    HcwPlant_,
    HcwPlantParams,
    clohessy_wiltshire_stm,
    discretize_hcw,
    hcw_continuous_matrices,
    natural_motion_circumnavigation,
)
from drake_inspect.horizon_covariance import HorizonCovariance
from drake_inspect.inspection_loop import AddInspectionLoop, BuildInspectionDiagram, InspectionLoop
from drake_inspect.measurement_model import NOISE_MODELS, MeasurementModel, SensorParams
from drake_inspect.meshcat_live import LiveInspectionScene
from drake_inspect.mpc_controller import InspectionMpcController, PlanSource
from drake_inspect.mpc_program import (
    ConstraintCheck,
    InspectionMpcProgram,
    MpcParams,
    MpcPlan,
    MpcSolution,
    SafetyRows,
    SolverStatus,
    covariance_channels,
    safety_rows,
)
from drake_inspect.reference_mpc import solve_literal_transcription
from drake_inspect.scenario import Scenario, load_scenario
from drake_inspect.target import Target, TargetParams, cube_corner_points, cube_face_points
from drake_inspect.target_sensor import TargetPointSensor

__all__ = [
    "AddInspectionLoop",
    "AnimationParams",
    "BuildInspectionDiagram",
    "ClosedLoopRun",
    "ConstraintCheck",
    "CovarianceEstimator",
    "DispersionParams",
    "EstimatorParams",
    "FaultParams",
    "HcwPlant",
    "HcwPlantParams",
    "HcwPlant_",
    "HorizonCovariance",
    "InspectionLoop",
    "InspectionMpcController",
    "InspectionMpcProgram",
    "InspectionScene",
    "LiveInspectionScene",
    "MeasurementModel",
    "NOISE_MODELS",
    "MpcParams",
    "MpcPlan",
    "MpcSolution",
    "NavigationError",
    "PlanSource",
    "SafetyRows",
    "Scenario",
    "SceneGeometry",
    "SensorParams",
    "SolverStatus",
    "Target",
    "TargetParams",
    "TargetPointSensor",
    "clohessy_wiltshire_stm",
    "covariance_channels",
    "cube_corner_points",
    "cube_face_points",
    "discretize_hcw",
    "hcw_continuous_matrices",
    "load_scenario",
    "natural_motion_circumnavigation",
    "record_animation",
    "run_closed_loop",
    "propagate_blocks",
    "safety_rows",
    "solve_literal_transcription",
    "write_animation_html",
]
