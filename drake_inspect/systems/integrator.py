"""The one integrator setting of the truth plants (HcwPlant, OrbitalPlant): scheme, accuracy, how to apply them.

Drake 1.51's error control (IntegratorBase::CalcStateChangeNorm, systems/analysis/integrator_base.cc) takes
the infinity norm of the local error estimate with every weight 1 (q and z; v times a characteristic time of
1 s) and no scaling by the state's size, whatever the class doc says of relative accuracy.  So the accuracy
is absolute, in the state's units (km and km/s) per step.

* HcwPlant: the state is the relative motion itself (km scale); at 1e-10 the integrated truth is the MPC's
  exact ZOH model to ~1e-10 km.
* OrbitalPlant: the target's 6778 km position sets the step (~6 s, 9300 steps in ten orbits): 1e-10 km is
  1.5e-14 of |R|.  The agent's offset rho, whose errors scale with |rho| / |R|, is then integrated far beyond
  need.  Measured over ten orbits (two-body, e = 0.01, the 100 m NMC) against Lagrange's f and g for both
  spacecraft: at 1e-10, relative state 2e-10 km (the reference's own rounding floor) and 6e-15 km/s, target
  1.5e-7 km; at 1e-8 (half the steps) 3e-10 km, 4e-13 km/s, target 1e-5 km; at 1e-6 (a fifth) 1.3e-8 km,
  3e-11 km/s, target 7e-4 km.  Below ~1e-11 the tolerance nears the rounding of |R| (1.5e-12 km) and buys
  nothing (tests/test_orbital_plant.py).
"""

from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator

#: The integrator (a Simulator flag for ResetIntegratorFromFlags): Runge-Kutta 5(4), error controlled.
INTEGRATOR_SCHEME = "runge_kutta5"
#: Its target accuracy, absolute (km and km/s per step; see the module's notes).
INTEGRATOR_ACCURACY = 1e-10


def configure_integrator(simulator: Simulator, max_step_s: float) -> None:
    """Sets ``simulator``'s integrator to :data:`INTEGRATOR_SCHEME` at :data:`INTEGRATOR_ACCURACY`.

    Steps are at most ``max_step_s`` (s).
    """
    ResetIntegratorFromFlags(simulator, INTEGRATOR_SCHEME, max_step_s)
    simulator.get_mutable_integrator().set_target_accuracy(INTEGRATOR_ACCURACY)
