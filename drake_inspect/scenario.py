"""The whole inspection scenario: every parameter, its YAML form and its checks."""

import dataclasses
import math
from pathlib import Path

import numpy as np
import yaml
from pydrake.common.yaml import yaml_load_typed

from drake_inspect.dispersion import DispersionParams
from drake_inspect.dynamics.hcw import natural_motion_circumnavigation
from drake_inspect.dynamics.params import PlantParams
from drake_inspect.estimation.params import EstimatorParams
from drake_inspect.mpc.params import MpcParams
from drake_inspect.sensing.params import SensorParams
from drake_inspect.sensing.target import TargetParams
from drake_inspect.systems.faults import FaultParams
from drake_inspect.validation import check_types, require_positive, require_vector, use_builtin_numbers

#: r_min must exceed the cube's circumradius R_c = sqrt(3)/2 d by a margin of one R_c more (r_min > 2 R_c):
#: the paper's keep-out holds at the samples only, and paper.yaml's continuous trajectory dips to 0.87 r_min
#: between them (43.6 m of 50 m); with the margin even a dip to half of r_min stays outside the sphere
#: about the cube.  Table 1: R_c = 0.87 m against r_min = 50 m.
KEEP_OUT_CIRCUMRADII = 2.0


def circumradius_km(side_length_km: float) -> float:
    """R_c = sqrt(3)/2 d, km: the radius of the sphere through the cube's corners."""
    return 0.5 * math.sqrt(3.0) * side_length_km


def _table1_initial_state() -> list[float]:
    # Table 1's x(t_0) is the NMC with b = 0.5 km, phi = 0 at the unrounded n.
    return natural_motion_circumnavigation(0.5, 0.0, PlantParams().mean_motion_rad_s).tolist()


@dataclasses.dataclass
class Scenario:
    """Table 1 of the paper, grouped by the system each parameter belongs to."""

    # dt, s: discretization step, sensor sample period and MPC period.
    time_step_s: float = 60.0
    # t_f, in orbital periods T of the target (Table 1: one period).
    duration_orbits: float = 1.0
    # x(t_0), km and km/s: [r_x, r_y, r_z, v_x, v_y, v_z] in LVLH (the target's true LVLH frame under an
    # orbital truth).
    initial_state: list[float] = dataclasses.field(default_factory=_table1_initial_state)
    # The truth plant (hcw, two_body, j2), the target's orbit and the agent's mass.
    plant: PlantParams = dataclasses.field(default_factory=PlantParams)
    sensor: SensorParams = dataclasses.field(default_factory=SensorParams)
    # The target's points of interest and its spin.
    target: TargetParams = dataclasses.field(default_factory=TargetParams)
    estimator: EstimatorParams = dataclasses.field(default_factory=EstimatorParams)
    mpc: MpcParams = dataclasses.field(default_factory=MpcParams)
    # Faults (dropout, thrusters, navigation error); the default is none.
    faults: FaultParams = dataclasses.field(default_factory=FaultParams)
    # Seeded initial-state and initial-estimate dispersion; the default is none.
    dispersion: DispersionParams = dataclasses.field(default_factory=DispersionParams)

    def validate(self) -> None:
        """Raises ValueError naming the first field that breaks its rule.

        Numpy scalars and arrays in any field are first replaced, in place, by
        the equal Python numbers and lists (so that the scenario serializes).
        """
        use_builtin_numbers(self)
        check_types(self, Scenario)
        require_positive("time_step_s", self.time_step_s)
        require_positive("duration_orbits", self.duration_orbits)
        self.plant.validate("plant")
        self.sensor.validate("sensor")
        self.target.validate("target")
        self.estimator.validate("estimator")
        self.mpc.validate("mpc")
        self.faults.validate("faults")
        self.dispersion.validate("dispersion")
        reach = KEEP_OUT_CIRCUMRADII * circumradius_km(self.sensor.cube_side_length_km)
        if not self.mpc.min_distance_km > reach:
            raise ValueError(
                f"mpc.min_distance_km must be > {KEEP_OUT_CIRCUMRADII:g} x the target's circumradius "
                f"sqrt(3)/2 sensor.cube_side_length_km = {reach:.6g} km (the keep-out sphere must hold the cube "
                f"with a margin), got {self.mpc.min_distance_km!r}"
            )
        if not self.mpc.predict_shadow and self.sensor.shadow_model == "none":
            raise ValueError(
                "mpc.predict_shadow: false needs a shadow to be blind to (sensor.shadow_model is 'none'): "
                "it would change nothing"
            )
        state = require_vector("initial_state", self.initial_state, 6)
        distance = float(np.linalg.norm(state[:3]))
        if distance < self.mpc.min_distance_km:
            raise ValueError(
                f"initial_state must lie outside the keep-out sphere: |r| = {distance:.6g} km "
                f"< mpc.min_distance_km = {self.mpc.min_distance_km:.6g} km"
            )
        dispersed = float(np.linalg.norm(self.dispersion.initial_state(state)[:3]))
        if dispersed < self.mpc.min_distance_km:
            raise ValueError(
                f"dispersion (seed {self.dispersion.seed}) puts initial_state inside the keep-out sphere: "
                f"|r| = {dispersed:.6g} km < mpc.min_distance_km = {self.mpc.min_distance_km:.6g} km"
            )

    def with_overrides(self, solver: str | None = None, duration_s: float | None = None) -> "Scenario":
        """A copy with the solver and t_f (s) replaced where given (a sim's --solver and --duration), validated."""
        scenario = dataclasses.replace(self)
        if solver is not None:
            scenario.mpc = dataclasses.replace(scenario.mpc, solver=solver)
        if duration_s is not None:
            if not duration_s > 0:
                raise ValueError(f"duration must be > 0 s, got {duration_s}")
            scenario.duration_orbits = duration_s / scenario.plant.orbital_period_s
        scenario.validate()
        return scenario

    @property
    def duration_s(self) -> float:
        """t_f, s."""
        return self.duration_orbits * self.plant.orbital_period_s

    @property
    def num_steps(self) -> int:
        """MPC steps t_i = i dt with t_i < t_f."""
        return max(1, math.ceil(self.duration_s / self.time_step_s - 1e-9))

    def steps_simulated(self, time_s: float) -> int:
        """The MPC steps a simulation at ``time_s`` (s) has passed, at most num_steps: what progress counts."""
        return min(self.num_steps, int(time_s / self.time_step_s + 1e-9))


def load_scenario(path: str | Path) -> Scenario:
    """Reads a scenario YAML file; fields left out keep Table 1's value (an empty or comment-only file: Table 1).

    Raises ValueError for an unknown or misspelled key, a value of the wrong
    type, or a value that breaks its rule.
    """
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"scenario file {str(path)!r} does not exist")
    try:
        text = path.read_text()
        data = yaml.safe_load(text)
        if data is None:  # nothing but comments or blanks: every field keeps Table 1's value
            scenario = Scenario()
        else:
            # Before yaml_load_typed, whose type errors do not name the whole field.
            check_types(data, Scenario, from_yaml=True)
            scenario = yaml_load_typed(schema=Scenario, data=text)
    except yaml.MarkedYAMLError as error:
        mark = error.problem_mark
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        raise ValueError(f"{path}: not valid YAML{where}: {error.problem or error.context}") from None
    except yaml.YAMLError as error:
        raise ValueError(f"{path}: not valid YAML: {error}") from None
    except OSError as error:
        raise ValueError(f"{path}: cannot be read: {error.strerror}") from None
    except (RuntimeError, ValueError, TypeError) as error:
        raise ValueError(f"{path}: {error}") from None
    scenario.validate()
    return scenario
