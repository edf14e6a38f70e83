"""The noise models, one module each: ``sensor.noise_model`` -> :class:`NoiseModel`.

A new model is one module that defines a ``NoiseModel`` and one line in :data:`NOISE_MODELS`.
"""

from drake_inspect.sensing.noise import isotropic, range_bearing
from drake_inspect.sensing.noise.base import NoiseModel

#: sensor.noise_model -> its V_j, dV_j/dr and inverse range: a new model is one entry.
NOISE_MODELS: dict[str, NoiseModel] = {
    "isotropic": isotropic.MODEL,
    "range_bearing": range_bearing.MODEL,
}

__all__ = ["NOISE_MODELS", "NoiseModel"]
