"""The paper's isotropic noise (eq. 16): V_j = (zeta |r|^2 + eps) I, |r| the distance to the target's centre."""

import numpy as np

from drake_inspect.sensing.geometry import squared_norm
from drake_inspect.sensing.noise.base import NoiseModel, distance_for_scaled_variance


def covariance(model, position_km, relative_km) -> np.ndarray:
    blocks = np.asarray(model.isotropic_variance(position_km))[..., None, None, None] * np.eye(3)
    return np.broadcast_to(blocks, relative_km.shape[:-1] + (3, 3)).copy()


def gradient(model, position_km, relative_km) -> np.ndarray:
    # d/dr_i of v(r) I, from the model's own v by central differences of its quadratic (exact for eq. 16).
    position = np.asarray(position_km, dtype=float)
    step = 1e-3 * np.maximum(np.sqrt(squared_norm(position)), 1e-6)[..., None, None]
    offsets = step * np.eye(3)
    slope = (
        model.isotropic_variance(position[..., None, :] + offsets)
        - model.isotropic_variance(position[..., None, :] - offsets)
    ) / (2 * step[..., 0])
    blocks = np.eye(3)[:, :, None] * slope[..., None, None, :]
    return np.broadcast_to(blocks[..., None, :, :, :], relative_km.shape[:-1] + (3, 3, 3)).copy()


def distance_for_variance(model, variance_km2: float) -> float:
    params = model.sensor
    return distance_for_scaled_variance(params.variance_distance_scale, params.min_variance_km2, variance_km2)


MODEL = NoiseModel(covariance, gradient, distance_for_variance)
