"""Builders the tests share: measurement models of Table 1's scenario with other sensor or target fields."""

from drake_inspect.dynamics.hcw import HcwPlantParams
from drake_inspect.scenario import Scenario
from drake_inspect.sensing.model import MeasurementModel
from drake_inspect.sensing.params import SensorParams
from drake_inspect.sensing.target import Target, TargetParams


def table1_model(sensor: SensorParams | None = None, target: TargetParams | None = None) -> MeasurementModel:
    """The model of Table 1's scenario with ``sensor`` and ``target`` in place of its own (both whole sections)."""
    scenario = Scenario()
    if sensor is not None:
        scenario.sensor = sensor
    if target is not None:
        scenario.target = target
    return MeasurementModel.from_scenario(scenario)


def model_on(sensor: SensorParams, target: Target) -> MeasurementModel:
    """``sensor`` on an explicit ``target`` (e.g. points given one by one), at Table 1's orbit."""
    return MeasurementModel(sensor, target, HcwPlantParams())
