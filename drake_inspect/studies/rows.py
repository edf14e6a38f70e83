"""A sweep's rows as CSV: column types, the table of one row type, reading and writing them.

Column types: ``bool`` (written 1/0), ``int``, ``float`` (written exactly, repr), ``str`` and
``tuple[float, ...]`` (one column of space-separated numbers, e.g. a per-step time series).
"""

from __future__ import annotations

import csv
import dataclasses
import io
import typing
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any, Generic, TypeVar

from drake_inspect.files import replace_file

Task = TypeVar("Task")
Row = TypeVar("Row")


def _formatter(kind: Any) -> tuple[Callable[[Any], str], Callable[[str], Any]]:
    """(to text, from text) for one column type."""
    if kind is bool:

        def parse_bool(text: str) -> bool:
            if text not in ("0", "1"):
                raise ValueError(f"must be 0 or 1, got {text!r}")
            return text == "1"

        return (lambda value: "1" if value else "0"), parse_bool
    if kind is int:
        return (lambda value: str(int(value))), int
    if kind is float:
        return (lambda value: repr(float(value))), float
    if kind is str:
        return str, str
    if typing.get_origin(kind) is tuple and typing.get_args(kind) == (float, ...):
        return (lambda values: " ".join(repr(float(v)) for v in values)), (
            lambda text: tuple(float(v) for v in text.split())
        )
    raise TypeError(f"unsupported column type {kind!r} (bool, int, float, str or tuple[float, ...])")


@dataclasses.dataclass(frozen=True)
class RowTable(Generic[Task, Row]):
    """How the rows of one sweep are written to and read from CSV."""

    columns: tuple[str, ...]  # CSV header, in order
    key_columns: tuple[str, ...]  # the columns that hold a row's task key
    key: Callable[[Row], Task]  # the task a row answers
    to_csv: Callable[[Row], list[str]]  # one CSV record
    from_csv: Callable[[dict[str, str]], Row]  # inverse of to_csv; raises ValueError/KeyError if malformed

    @classmethod
    def of(cls, rows: type | dict[str, type], key: str | Sequence[str]) -> RowTable:
        """The table of dataclass rows (``rows`` the dataclass: every field a column, in order) or of
        dict rows (``rows`` maps column name -> type, in CSV order; a row has exactly these keys).

        ``key`` names the column (or columns, a tuple key) that holds a row's task.
        """
        if isinstance(rows, dict):
            columns, get, make = dict(rows), dict.__getitem__, dict
        elif dataclasses.is_dataclass(rows) and isinstance(rows, type):
            hints = typing.get_type_hints(rows)
            columns = {field.name: hints[field.name] for field in dataclasses.fields(rows)}
            get, make = getattr, lambda values: rows(**values)
        else:
            raise TypeError(f"rows must be a dataclass or a dict of column types, got {rows!r}")
        names = tuple(columns)
        missing = [name for name in _key_columns(key) if name not in columns]
        if missing:
            raise ValueError(f"key column(s) {missing} are not among the columns {list(names)}")
        formats = {name: _formatter(kind) for name, kind in columns.items()}

        def to_csv(row: Any) -> list[str]:
            return [formats[name][0](get(row, name)) for name in names]

        def from_csv(record: dict[str, str]) -> Any:
            return make({name: formats[name][1](record[name]) for name in names})

        return cls(names, _key_columns(key), _key_getter(key, get), to_csv, from_csv)


def _key_columns(key: str | Sequence[str]) -> tuple[str, ...]:
    return (key,) if isinstance(key, str) else tuple(key)


def _key_getter(key: str | Sequence[str], get: Callable[[Any, str], Any]) -> Callable[[Any], Any]:
    if isinstance(key, str):
        return lambda row: get(row, key)
    fields = tuple(key)
    return lambda row: tuple(get(row, name) for name in fields)


def read_rows(path: str | Path, table: RowTable) -> list:
    """The rows of a sweep CSV; a last line without its newline (cut by a kill) is dropped.

    Raises ValueError if the header is not ``table.columns`` or a complete line is malformed.
    """
    path = Path(path)
    with open(path, newline="") as stream:
        text = stream.read()
    if not text:
        return []
    if not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]
    reader = csv.DictReader(io.StringIO(text, newline=""))
    if tuple(reader.fieldnames or ()) != table.columns:
        raise ValueError(f"{path} does not hold these results: columns {reader.fieldnames} != {list(table.columns)}")
    rows = []
    for record in reader:
        try:
            if None in record or None in record.values():
                raise ValueError("wrong number of fields")
            rows.append(table.from_csv(record))
        except (KeyError, TypeError, ValueError) as error:
            raise ValueError(f"{path}, line {reader.line_num}: malformed row ({error})") from None
    return rows


def write_rows(path: str | Path, table: RowTable, rows: Iterable) -> None:
    """Writes the header and ``rows`` (in the order given), replacing ``path`` atomically."""

    def write(stream: io.TextIOBase) -> None:
        writer = csv.writer(stream)
        writer.writerow(table.columns)
        writer.writerows(table.to_csv(row) for row in rows)

    replace_file(Path(path), write)


def settings_path(csv_path: str | Path) -> Path:
    """Where the settings of the results in ``csv_path`` are kept: ``<stem>_settings.json`` beside it."""
    csv_path = Path(csv_path)
    return csv_path.with_name(f"{csv_path.stem}_settings.json")
