"""A config field's rule (what values it takes, whether it was added after data was built
without it), and the conversions every field goes through: a string to its type, a value to
TOML."""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from typing import Any

from ..errors import ConfigError


@dataclass(frozen=True)
class Rule:
    """What one config field accepts: a range (ge / gt / le / lt), a set of choices, or
    (`items`) a comma-separated list of some of those choices, none twice."""

    ge: float | None = None
    gt: float | None = None
    le: float | None = None
    lt: float | None = None
    choices: tuple | None = None
    items: tuple | None = None

    def allowed(self) -> str:
        if self.items is not None:
            return "a comma-separated list, none twice, of " + ", ".join(self.items)
        if self.choices is not None:
            return "one of " + ", ".join(_toml_value(c) if isinstance(c, bool) else str(c)
                                         for c in self.choices)
        parts = [f"{op} {_num(v)}" for op, v in ((">=", self.ge), (">", self.gt),
                                                  ("<=", self.le), ("<", self.lt)) if v is not None]
        return " and ".join(parts) or "any value"

    def ok(self, v) -> bool:
        if self.items is not None:
            got = str(v).split(",")
            return bool(v) and set(got) <= set(self.items) and len(set(got)) == len(got)
        if self.choices is not None:
            return v in self.choices
        return ((self.ge is None or v >= self.ge) and (self.gt is None or v > self.gt)
                and (self.le is None or v <= self.le) and (self.lt is None or v < self.lt))


def _num(v: float) -> str:
    return f"{int(v):,}" if float(v).is_integer() and abs(v) >= 10_000 else f"{v:g}"


def rule(default, added: bool = False, **kw):
    """A dataclass field with its rule next to it: `x: float = rule(1.0, gt=0)`.

    `added=True` marks a field added after data was built without it: while it holds its
    default it is left out of the written config (`to_dict`) and of the hash (`data_dict`),
    so every config that predates it keeps its files and its hash. A new option is this one
    line; nothing else in the config has to know it."""
    return field(default=default, metadata={"rule": Rule(**kw), "added": added})


def _drop_added_defaults(d: dict, section) -> None:
    """Take out of `d` (the dict of dataclass `section`) each `added` field at its default."""
    for f in dataclasses.fields(section):
        if f.metadata.get("added") and f.name in d and d[f.name] == f.default:
            del d[f.name]


def _check(f: dataclasses.Field, value: Any, dotted: str, source: str) -> None:
    r = f.metadata.get("rule")
    if r is None or value is None:
        return
    if not r.ok(value):
        raise ConfigError(f"{dotted} = {value!r} ({source}): must be {r.allowed()}")


_ARTICLE = {"bool": "a", "int": "an", "float": "a", "str": "a"}


def _coerce(value: Any, type_name: Any, where: str) -> Any:
    """`value` as the field's type (int, float, bool, str, optionally None), strings parsed."""
    text = str(type_name)
    base = next(t for t in ("bool", "int", "float", "str") if t in text)
    optional = "None" in text
    if value is None:
        if optional:
            return None
        raise ConfigError(f"{where}: a value is required ({base})")
    if isinstance(value, str):
        return _parsed(value, base, optional, where)
    ok = {"bool": isinstance(value, bool),
          "int": isinstance(value, int) and not isinstance(value, bool),
          "float": isinstance(value, (int, float)) and not isinstance(value, bool),
          "str": isinstance(value, str)}[base]
    if not ok and base == "int" and isinstance(value, float) and value.is_integer():
        return int(value)
    if not ok:
        raise ConfigError(f"{where}: {value!r} is not {_ARTICLE[base]} {base}")
    if base == "float":
        if not math.isfinite(value):
            raise ConfigError(f"{where}: {value!r} is not a finite number")
        return float(value)
    return value


def _parsed(value: str, base: str, optional: bool, where: str) -> Any:
    """A string as the field's type `base` (bool words, an int, a finite float, a str)."""
    low = value.strip().lower()
    if optional and low in ("none", "null", ""):
        return None
    try:
        if base == "bool":
            if low in ("true", "1", "yes", "on"):
                return True
            if low in ("false", "0", "no", "off"):
                return False
            raise ValueError
        if base == "int":
            return int(low)
        if base == "float":
            v = float(low)
            if not math.isfinite(v):
                raise ValueError
            return v
    except ValueError:
        raise ConfigError(f"{where}: {value!r} is not {_ARTICLE[base]} {base}") from None
    return value


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else ("inf" if value > 0 else "-inf")
    if isinstance(value, (int,)):
        return str(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {value!r} as TOML")
