"""The scenario's ``plant`` section: which truth the agent flies under, the target's orbit and the agent's mass."""

import dataclasses

from drake_inspect.dynamics.hcw import HcwPlantParams
from drake_inspect.dynamics.orbit import EARTH_RADIUS_KM, GRAVITY_MODELS
from drake_inspect.validation import require_choice, require_finite

#: The truth plants: the MPC's own linear HCW model, or the orbital truth under one of the gravity models.
PLANT_MODELS = ("hcw", *GRAVITY_MODELS)
#: The elements beside a that only the orbital truths use.
ORBIT_ELEMENTS = ("eccentricity", "inclination_deg", "raan_deg", "argument_of_perigee_deg", "true_anomaly_deg")


@dataclasses.dataclass
class PlantParams(HcwPlantParams):
    """The truth plant, the target's Keplerian elements at t = 0 and the agent's mass: one flat YAML mapping.

    mu, the semi-major axis a and the mass are :class:`~drake_inspect.dynamics.hcw.HcwPlantParams`'
    (the MPC and the estimator plan with HCW at n = sqrt(mu / a^3) under every truth); the other
    elements place the target's orbit for the orbital truths (``two_body``, ``j2``).  Under ``hcw``
    they have no effect, so any of them away from its default is an error there.
    """

    # The truth plant: "hcw" (HcwPlant, the MPC's own model about a circular orbit of radius a),
    # "two_body" (OrbitalPlant, point-mass gravity) or "j2" (OrbitalPlant, point mass plus Earth's J2).
    model: str = "hcw"
    # e: the target orbit's eccentricity, in [0, 1), its perigee a (1 - e) above Earth's radius.
    eccentricity: float = 0.0
    # i, deg: inclination of the target's orbit plane to Earth's equator, in [0, 180].
    inclination_deg: float = 51.6
    # Omega, deg: right ascension of the ascending node.
    raan_deg: float = 0.0
    # omega, deg: argument of perigee, from the ascending node.
    argument_of_perigee_deg: float = 0.0
    # nu_0, deg: the target's true anomaly at t = 0, from perigee.
    true_anomaly_deg: float = 0.0

    def validate(self, prefix: str = "plant") -> None:
        super().validate(prefix)
        require_choice(f"{prefix}.model", self.model, PLANT_MODELS)
        require_finite(f"{prefix}.eccentricity", self.eccentricity)
        for name in ORBIT_ELEMENTS[1:]:
            require_finite(f"{prefix}.{name}", getattr(self, name))
        if self.model == "hcw":
            defaults = PlantParams()
            for name in ORBIT_ELEMENTS:
                if getattr(self, name) != getattr(defaults, name):
                    raise ValueError(
                        f"{prefix}.{name} = {getattr(self, name)!r} has no effect under {prefix}.model = 'hcw' "
                        f"(HCW is a circular orbit of radius {prefix}.semi_major_axis_km): leave it at "
                        f"{getattr(defaults, name)!r} or choose {prefix}.model two_body or j2"
                    )
            return
        if not 0 <= self.eccentricity < 1:
            raise ValueError(f"{prefix}.eccentricity must be in [0, 1), got {self.eccentricity!r}")
        perigee_km = self.semi_major_axis_km * (1.0 - self.eccentricity)
        if perigee_km <= EARTH_RADIUS_KM:
            raise ValueError(
                f"{prefix}.semi_major_axis_km and {prefix}.eccentricity must put the perigee a (1 - e) above "
                f"Earth's radius {EARTH_RADIUS_KM} km, got {perigee_km!r} km"
            )
        if not 0 <= self.inclination_deg <= 180:
            raise ValueError(f"{prefix}.inclination_deg must be in [0, 180] deg, got {self.inclination_deg!r}")

    @property
    def orbital(self) -> bool:
        """The truth is the OrbitalPlant (two_body or j2), not HCW."""
        return self.model != "hcw"
