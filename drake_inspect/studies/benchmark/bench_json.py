"""bench.json: a :class:`~.records.BenchmarkReport` as strict JSON, and read back into the same records.

A value not measured (NaN) is written as null, so that any JSON reader takes the file; reading puts NaN
back into every float field.  Reading is strict: a missing or unknown key raises ValueError naming it.
"""

from __future__ import annotations

import dataclasses
import json
import math
import types
import typing
from pathlib import Path

from drake_inspect.files import replace_text
from drake_inspect.studies.benchmark.records import BenchmarkReport

BENCH_JSON = "bench.json"


def _plain(value):
    """``value`` (from dataclasses.asdict) with tuples as lists and NaN as None."""
    if isinstance(value, dict):
        return {key: _plain(v) for key, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, float) and math.isnan(value):
        return None
    return value


def to_json(report: BenchmarkReport) -> str:
    return json.dumps(_plain(dataclasses.asdict(report)), indent=2, allow_nan=False)


def _decode(kind, data, where: str):
    origin, args = typing.get_origin(kind), typing.get_args(kind)
    if origin in (typing.Union, types.UnionType):
        options = [a for a in args if a is not type(None)]
        if data is None and len(options) < len(args):
            return None
        if len(options) != 1:
            raise TypeError(f"{where}: cannot decode the union {kind}")
        return _decode(options[0], data, where)
    if dataclasses.is_dataclass(kind):
        if not isinstance(data, dict):
            raise ValueError(f"{where}: expected a mapping for {kind.__name__}, got {type(data).__name__}")
        hints = typing.get_type_hints(kind)
        names = [f.name for f in dataclasses.fields(kind)]
        unknown, missing = set(data) - set(names), set(names) - set(data)
        if unknown or missing:
            raise ValueError(
                f"{where}: {kind.__name__} keys differ: unknown {sorted(unknown)}, missing {sorted(missing)}"
            )
        return kind(**{name: _decode(hints[name], data[name], f"{where}.{name}") for name in names})
    if origin is dict:
        return {key: _decode(args[1], value, f"{where}.{key}") for key, value in data.items()}
    if origin is list:
        return [_decode(args[0], value, f"{where}[{i}]") for i, value in enumerate(data)]
    if origin is tuple:
        return tuple(_decode(args[0], value, f"{where}[{i}]") for i, value in enumerate(data))
    if kind is float:
        return float("nan") if data is None else float(data)
    if kind in (int, str, bool):
        if not isinstance(data, kind):
            raise ValueError(f"{where}: expected {kind.__name__}, got {data!r}")
        return data
    raise TypeError(f"{where}: no decoder for {kind}")


def from_json(text: str) -> BenchmarkReport:
    """The report of a bench.json text; raises ValueError for a key or value its records do not have."""
    return _decode(BenchmarkReport, json.loads(text), "bench")


def write_bench_json(report: BenchmarkReport, output_dir: Path) -> Path:
    """``output_dir``/bench.json, replaced atomically."""
    path = Path(output_dir) / BENCH_JSON
    replace_text(path, to_json(report) + "\n")
    return path


def read_bench_json(path: Path) -> BenchmarkReport:
    return from_json(Path(path).read_text())
