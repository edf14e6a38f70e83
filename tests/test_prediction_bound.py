"""The one-sided prediction bounds the filter: P(t_{i+1}) <= P_pred(1|i) in the Loewner order, on Monte Carlo runs."""

import copy
from pathlib import Path

import numpy as np
import pytest

from drake_inspect.scenario import load_scenario
from drake_inspect.sim.closed_loop import run_closed_loop
from drake_inspect.studies.monte_carlo import seed_scenario
from drake_inspect.studies.prediction_bound import PredictionBound

SCENARIOS = Path(__file__).parents[1] / "sims" / "scenarios"
#: A few steps of dt from the start (a fraction of an orbit), enough to see points and to miss others.
STEPS = 6
#: The plan's alpha_1 meets x(t_{i+1}) to the solver's residual on the dynamics rows: SNOPT's 1e-6 on rows
#: scaled to metres is 1e-9 km at most (2.5e-12 km measured).
PLAN_GAP_KM = 1e-9


def short_monte_carlo_run(name: str, seed: int, side: str):
    """Seed ``seed`` of ``name`` for STEPS steps, the initial state dispersed (10 m, 1 cm/s per component).

    The nominal model the bound assumes: no navigation error, thrust error or dropout (none in these scenarios).
    The covariance does not depend on the measurement draws, so the dispersion is what makes seeds differ.
    """
    scenario = copy.deepcopy(load_scenario(SCENARIOS / f"{name}.yaml"))
    scenario.mpc.visibility_smoothing_side = side
    scenario.dispersion.initial_position_sigma_km = 0.01
    scenario.dispersion.initial_velocity_sigma_km_s = 1e-5
    seeded = seed_scenario(scenario, seed).with_overrides(duration_s=STEPS * scenario.time_step_s)
    return run_closed_loop(seeded)


@pytest.mark.parametrize(
    "name, seed",
    [
        ("camera", 0),
        ("sunlit", 0),
        pytest.param("camera", 1, marks=pytest.mark.slow),
        pytest.param("sunlit", 1, marks=pytest.mark.slow),
    ],
)
def test_the_one_sided_prediction_bounds_the_filters_covariance_at_every_step(name, seed):
    run = short_monte_carlo_run(name, seed, "one_sided")
    dut = PredictionBound(run)
    assert dut.plan_gap_km.max() < PLAN_GAP_KM
    # Every step and point: lambda_min(P_pred(1|i) - P(t_{i+1})) >= -16 eps lambda_max(P-) (the rounding of the
    # filter's Joseph form against the prediction's weighted form of one update; no solver tolerance enters,
    # the prediction is evaluated at x(t_{i+1}) itself).
    np.testing.assert_array_less(-dut.tolerance, dut.min_eigenvalue + 1e-300)
    assert dut.holds.all()
    if seed == 0:
        # Both sides of the bound exercised: points measured (where it is tight) and points hidden.
        seen = run.visible[1:]
        assert 0 < seen.sum() < seen.size


def test_the_centred_prediction_does_not_bound_the_filter():
    # sig > 0 where the hard gate fails: the prediction credits a measurement of a hidden point.
    dut = PredictionBound(short_monte_carlo_run("camera", 0, "centred"))
    assert not dut.holds.all()
    assert dut.min_eigenvalue.min() < -1e3 * dut.tolerance.max()
