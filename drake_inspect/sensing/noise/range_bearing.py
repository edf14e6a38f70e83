"""A camera's range-bearing noise: V_j = sigma_r^2 u_j u_j^T + sigma_c^2 (I - u_j u_j^T).

sigma_r^2 = zeta_r rho_j^2 + eps along the line of sight u_j = l_j / rho_j, sigma_c^2 = zeta_c rho_j^2 + eps
across it, rho_j = |l_j| the range to point j.
"""

import numpy as np

from drake_inspect.sensing.geometry import squared_norm
from drake_inspect.sensing.noise.base import NoiseModel, distance_for_scaled_variance


def covariance(model, position_km, relative_km) -> np.ndarray:
    params = model.sensor
    squared = squared_norm(relative_km)
    along = relative_km[..., :, None] * relative_km[..., None, :] / squared[..., None, None]
    range_variance = params.range_variance_scale * squared + params.min_variance_km2
    cross_variance = params.cross_range_variance_scale * squared + params.min_variance_km2
    return range_variance[..., None, None] * along + cross_variance[..., None, None] * (np.eye(3) - along)


def gradient(model, position_km, relative_km) -> np.ndarray:
    params = model.sensor
    squared = squared_norm(relative_km)
    rho = np.sqrt(squared)
    u = relative_km / rho[..., None]
    along = u[..., :, None] * u[..., None, :]
    range_variance = params.range_variance_scale * squared + params.min_variance_km2
    cross_variance = params.cross_range_variance_scale * squared + params.min_variance_km2
    # V = sigma_c^2 I + (sigma_r^2 - sigma_c^2) u u^T; d sigma^2/dr = 2 zeta l; du/dr_i = (e_i - u u_i) / rho.
    du = (np.eye(3) - along) / rho[..., None, None]  # (..., a, 3 component, 3 i)
    d_along = np.einsum("...ai,...b->...abi", du, u) + np.einsum("...a,...bi->...abi", u, du)
    d_range = 2 * params.range_variance_scale * relative_km
    d_cross = 2 * params.cross_range_variance_scale * relative_km
    return (
        np.eye(3)[:, :, None] * d_cross[..., None, None, :]
        + along[..., None] * (d_range - d_cross)[..., None, None, :]
        + (range_variance - cross_variance)[..., None, None, None] * d_along
    )


def distance_for_variance(model, variance_km2: float) -> float:
    # The larger of sigma_r^2 and sigma_c^2 bounds every eigenvalue.
    params = model.sensor
    scale = max(params.range_variance_scale, params.cross_range_variance_scale)
    return distance_for_scaled_variance(scale, params.min_variance_km2, variance_km2)


MODEL = NoiseModel(covariance, gradient, distance_for_variance)
