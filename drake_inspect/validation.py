"""The rules every parameter dataclass is checked against, in one place.

Each helper raises ``ValueError`` whose message starts with the dotted field
name and states the rule, so that a bad scenario file can be fixed from the
message alone.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import typing
from collections.abc import Sequence
from typing import Any

import numpy as np


def require_number(name: str, value: float) -> None:
    """A real number: int, float or a numpy integer or float (not a bool, string or None)."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | float | np.integer | np.floating):
        raise ValueError(f"{name} must be a number, got {value!r}")


def require_finite(name: str, value: float) -> None:
    require_number(name, value)
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value!r}")


def require_positive(name: str, value: float) -> None:
    require_finite(name, value)
    if value <= 0:
        raise ValueError(f"{name} must be > 0, got {value!r}")


def require_non_negative(name: str, value: float) -> None:
    require_finite(name, value)
    if value < 0:
        raise ValueError(f"{name} must be >= 0, got {value!r}")


def require_probability(name: str, value: float) -> None:
    require_finite(name, value)
    if not 0 <= value <= 1:
        raise ValueError(f"{name} must be in [0, 1], got {value!r}")


def _is_integer(value: object) -> bool:
    return isinstance(value, int | np.integer) and not isinstance(value, bool | np.bool_)


def require_positive_int(name: str, value: int) -> None:
    if not _is_integer(value) or value < 1:
        raise ValueError(f"{name} must be an integer >= 1, got {value!r}")


def require_non_negative_int(name: str, value: int) -> None:
    if not _is_integer(value) or value < 0:
        raise ValueError(f"{name} must be an integer >= 0, got {value!r}")


def require_less(name_low: str, low: float, name_high: str, high: float) -> None:
    if not low < high:
        raise ValueError(f"{name_low} must be < {name_high}, got {low!r} >= {high!r}")


def require_choice(name: str, value: str, choices: Sequence[str]) -> None:
    if value not in choices:
        raise ValueError(f"{name} must be one of {list(choices)}, got {value!r}")


def _numeric_array(name: str, value: object) -> np.ndarray:
    """``value`` as a float array, if every entry is a number (no bool, string or None)."""
    try:
        array = np.asarray(value)
    except ValueError:
        raise ValueError(f"{name} must be a rectangular array of numbers, got {value!r}") from None
    if array.dtype.kind not in "iuf":
        for index, entry in np.ndenumerate(np.asarray(value, dtype=object)):
            require_number(f"{name}{list(index)}", entry)
    return array.astype(float)


def require_vector(name: str, value: Sequence[float], size: int) -> np.ndarray:
    array = _numeric_array(name, value)
    if array.shape != (size,):
        raise ValueError(f"{name} must have {size} entries, got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite, got {array.tolist()}")
    return array


def require_spd(name: str, value: Sequence[Sequence[float]], size: int) -> np.ndarray:
    """Checks a covariance: square of ``size``, finite, symmetric, positive definite."""
    matrix = _numeric_array(name, value)
    if matrix.shape != (size, size):
        raise ValueError(f"{name} must be a {size}x{size} matrix, got shape {matrix.shape}")
    if not np.all(np.isfinite(matrix)):
        raise ValueError(f"{name} must be finite")
    if not np.allclose(matrix, matrix.T, rtol=1e-12, atol=0.0):
        raise ValueError(f"{name} must be symmetric")
    if np.linalg.eigvalsh(matrix).min() <= 0:
        raise ValueError(f"{name} must be positive definite")
    return matrix


def check_types(value: Any, schema: Any, name: str = "", *, from_yaml: bool = False) -> None:
    """Raises ValueError naming the dotted field whose value lacks the type of its annotation.

    Walks a dataclass instance (with ``from_yaml``, the parsed YAML mapping
    for it) along the annotations: float fields take numbers (numpy's too),
    int fields integers, bool fields true/false, str fields strings,
    list[...] fields lists of those, dataclass fields their dataclass.  From
    YAML it accepts what Drake's yaml_load_typed converts (numbers written as
    strings, integral floats in int fields) and leaves unknown keys to it;
    yaml_load_typed names only the last part of a field, or none when a
    string does not parse as a number.
    """
    if dataclasses.is_dataclass(schema):
        hints = typing.get_type_hints(schema)
        if from_yaml:
            if not isinstance(value, dict):
                raise ValueError(f"{name or 'the file'} must be a mapping of fields, got {value!r}")
            items = [(key, item) for key, item in value.items() if key in hints]
        elif not isinstance(value, schema):
            raise ValueError(f"{name} must be a {schema.__name__}, got {value!r}")
        else:
            items = [(field.name, getattr(value, field.name)) for field in dataclasses.fields(schema)]
        for key, item in items:
            check_types(item, hints[key], f"{name}.{key}" if name else key, from_yaml=from_yaml)
        return
    if typing.get_origin(schema) is list:
        if isinstance(value, str) or not isinstance(value, Sequence | np.ndarray):
            raise ValueError(f"{name} must be a list, got {value!r}")
        (item_schema,) = typing.get_args(schema)
        for index, item in enumerate(value):
            check_types(item, item_schema, f"{name}[{index}]", from_yaml=from_yaml)
        return
    if schema in (int, float) and from_yaml:
        if isinstance(value, str):
            with contextlib.suppress(ValueError):
                schema(value)
                return
        if schema is int and isinstance(value, float) and value.is_integer():
            return
    if schema is int and not _is_integer(value):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    if schema is float:
        require_number(name, value)
    if schema is bool and not isinstance(value, bool | np.bool_):
        raise ValueError(f"{name} must be true or false, got {value!r}")
    if schema is str and not isinstance(value, str):
        raise ValueError(f"{name} must be a string, got {value!r}")


def builtin_numbers(value: Any) -> Any:
    """``value`` with numpy scalars and arrays (also inside lists) as Python numbers and lists."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, list | tuple):
        return type(value)(builtin_numbers(item) for item in value)
    return value


def use_builtin_numbers(params: Any) -> None:
    """Replaces numpy scalars and arrays in a dataclass tree by Python numbers and lists, in place.

    Equal values, so the run is the same; the parameters then serialize to
    JSON and YAML (summary.json, a sweep's settings file).
    """
    for field in dataclasses.fields(params):
        value = getattr(params, field.name)
        if dataclasses.is_dataclass(value):
            use_builtin_numbers(value)
        else:
            setattr(params, field.name, builtin_numbers(value))
