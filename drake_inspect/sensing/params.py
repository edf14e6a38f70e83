"""The camera's parameters: noise model, visibility gates, the sun, and the seeds of its draws."""

import dataclasses

from drake_inspect.sensing.noise import NOISE_MODELS
from drake_inspect.sensing.shadow import SHADOW_MODELS
from drake_inspect.validation import (
    require_choice,
    require_finite,
    require_non_negative,
    require_non_negative_int,
    require_positive,
)


@dataclasses.dataclass
class SensorParams:
    """The camera: noise model, visibility gates, the sun, and the seeds of its draws."""

    # d, km: side of the cube whose points are inspected (1 m).
    cube_side_length_km: float = 1e-3
    # "isotropic" (eq. 16, the paper) or "range_bearing".
    noise_model: str = "isotropic"
    # zeta, dimensionless (km^2 of variance per km^2 of distance): isotropic V = (zeta |r|^2 + eps) I.
    variance_distance_scale: float = 1e-5
    # eps, km^2: variance floor of every noise model.
    min_variance_km2: float = 1e-8
    # zeta_r, dimensionless: range_bearing sigma_r^2 = zeta_r rho^2 + eps along the line of sight.
    range_variance_scale: float = 1e-3
    # zeta_c, dimensionless: range_bearing sigma_c^2 = zeta_c rho^2 + eps across it.
    cross_range_variance_scale: float = 1e-5
    # Self-occlusion gate: a face is seen iff n_f . u_j > cos(theta_view).
    self_occlusion: bool = False
    # theta_view, deg: maximum emission angle.
    max_emission_angle_deg: float = 60.0
    # Illumination gate: a face is lit iff n_f . s > cos(theta_sun).
    illumination: bool = False
    # theta_sun, deg: maximum sun incidence angle.
    max_sun_incidence_deg: float = 60.0
    # Field-of-view gate: b . (-u_j) > cos(theta_fov), b = -r/|r| the boresight.  Pointed at the centre it cannot
    # fail beyond R / sin(theta_fov) (R the points' largest |p_j|; 3.35 m for the 1 m cube at 15 deg), so at
    # r_min = 50 m it never acts (MeasurementModel.field_of_view_reach_km, docs/gates.md).
    field_of_view: bool = False
    # theta_fov, deg: half-angle of the field of view.
    field_of_view_half_angle_deg: float = 15.0
    # Sun-exclusion gate (whole camera): b . s < cos(theta_excl).
    sun_exclusion: bool = False
    # theta_excl, deg: the sun must stay this far off the boresight.
    sun_exclusion_angle_deg: float = 30.0
    # theta_0, deg: the sun's LVLH azimuth at t = 0 (theta = theta_0 + n t).
    sun_initial_angle_deg: float = 0.0
    # beta, deg: the sun's elevation above the orbit plane.
    sun_elevation_deg: float = 0.0
    # Earth's shadow on the target (sensing.shadow): "none" (the sun never sets), "cylindrical" or "conical"
    # (its umbra).  In shadow the illumination gate is off for every point, so it needs illumination: true.
    shadow_model: str = "none"
    # Seed of the measurement noise; sample i uses a generator seeded by (seed, i).
    noise_seed: int = 0
    # q, km^2 per step: each coordinate of each true point takes a random walk
    # theta(t_i) = theta(t_{i-1}) + w_i, w_i ~ N(0, q I) (eq. 12); 0 is the paper's
    # rigid target.  Drawn from noise_seed, on its own stream.
    point_random_walk_km2: float = 0.0

    def validate(self, prefix: str = "sensor") -> None:
        require_positive(f"{prefix}.cube_side_length_km", self.cube_side_length_km)
        require_choice(f"{prefix}.noise_model", self.noise_model, list(NOISE_MODELS))
        # zeta = 0 is a range-independent sensor; eps > 0 keeps V, and so every update, regular.
        require_non_negative(f"{prefix}.variance_distance_scale", self.variance_distance_scale)
        require_positive(f"{prefix}.min_variance_km2", self.min_variance_km2)
        require_non_negative(f"{prefix}.range_variance_scale", self.range_variance_scale)
        require_non_negative(f"{prefix}.cross_range_variance_scale", self.cross_range_variance_scale)
        # Angles from a face's normal or the boresight: at 90 deg or more a face would be seen (or lit)
        # from behind, through the cube, and a field of view would take in the half-space behind the camera.
        for name in ("max_emission_angle_deg", "max_sun_incidence_deg", "field_of_view_half_angle_deg"):
            value = getattr(self, name)
            require_finite(f"{prefix}.{name}", value)
            if not 0 < value < 90:
                raise ValueError(f"{prefix}.{name} must be in (0, 90) deg, got {value!r}")
        require_finite(f"{prefix}.sun_exclusion_angle_deg", self.sun_exclusion_angle_deg)
        # 0 deg would exclude nothing (switch the gate off instead), and the smooth gate's width
        # f (1 - |cos theta_excl|) would vanish with it (sensing.gates).
        if not 0 < self.sun_exclusion_angle_deg < 180:
            raise ValueError(
                f"{prefix}.sun_exclusion_angle_deg must be in (0, 180) deg, got {self.sun_exclusion_angle_deg!r}"
            )
        require_finite(f"{prefix}.sun_initial_angle_deg", self.sun_initial_angle_deg)
        require_finite(f"{prefix}.sun_elevation_deg", self.sun_elevation_deg)
        if not -90 <= self.sun_elevation_deg <= 90:
            raise ValueError(f"{prefix}.sun_elevation_deg must be in [-90, 90] deg, got {self.sun_elevation_deg!r}")
        require_choice(f"{prefix}.shadow_model", self.shadow_model, SHADOW_MODELS)
        if self.shadow_model != "none" and not self.illumination:
            raise ValueError(
                f"{prefix}.shadow_model = {self.shadow_model!r} needs {prefix}.illumination: true (the shadow "
                "switches the illumination gate off; without the gate it would change nothing)"
            )
        require_non_negative_int(f"{prefix}.noise_seed", self.noise_seed)
        require_non_negative(f"{prefix}.point_random_walk_km2", self.point_random_walk_km2)

    @property
    def gates(self) -> dict[str, bool]:
        """Which gates are on, by name."""
        return {
            "self_occlusion": self.self_occlusion,
            "illumination": self.illumination,
            "field_of_view": self.field_of_view,
            "sun_exclusion": self.sun_exclusion,
        }
