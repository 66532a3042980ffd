"""The parameter schema of every node (no rclpy): typed specs, validation, ConfigError.

Each core keeps its own table of :class:`ParamSpec` next to its code; the node shell
declares the table in one call (tps_shell.ros_params.declare), which returns name -> value
(None where a spec without a default was not set), and :func:`collect` types, range-checks
and fills in the defaults. Every problem is a :class:`ConfigError` whose message starts
with the parameter's name; tps_shell.runtime turns it into exit code 2.

A spec with ``default=REQUIRED`` has no default: the value must come from the YAML file
or the command line (the controller's physical parameters, the bridge's vehicle mass).
``default=None`` is an optional value that stays None when unset.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Iterable

REQUIRED = object()  # sentinel: the parameter has no default

# ROS parameter kinds (mapped to rclpy Parameter.Type by tps_shell.ros_params)
DOUBLE, INT, BOOL, STRING = "double", "integer", "bool", "string"
DOUBLE_ARRAY, STRING_ARRAY = "double_array", "string_array"
DOUBLE_OR_ARRAY = "double_or_array"  # dynamically typed: a double or a double array
KINDS = (DOUBLE, INT, BOOL, STRING, DOUBLE_ARRAY, STRING_ARRAY, DOUBLE_OR_ARRAY)


class ConfigError(ValueError):
    """An invalid or missing parameter; ``name`` is the parameter, the message starts with it."""

    def __init__(self, name: str, reason: str):
        super().__init__(f"invalid parameter '{name}': {reason}")
        self.name = name
        self.reason = reason


@dataclass(frozen=True)
class ParamSpec:
    """One ROS parameter: name, kind, description, default (or REQUIRED), constraints.

    ``lo``/``hi`` are inclusive bounds (also put into the ROS ParameterDescriptor);
    ``lo_open``/``hi_open`` make a bound exclusive (checked here only: descriptors cannot).
    ``choices``: the allowed values of a string (of each, for a string array); ``length``: the fixed length of an array.
    Every parameter is read-only: values are used at start-up, a later set must fail.
    """

    name: str
    kind: str
    description: str
    default: Any = REQUIRED
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    choices: tuple = ()
    length: int | None = None

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"{self.name}: unknown parameter kind {self.kind!r}")

    @property
    def constraint(self) -> str:
        """The constraint in words (descriptor ``additional_constraints``, docs)."""
        parts = []
        if self.lo is not None or self.hi is not None:
            left = "" if self.lo is None else f"{self.lo} {'<' if self.lo_open else '<='} "
            right = "" if self.hi is None else f" {'<' if self.hi_open else '<='} {self.hi}"
            parts.append(f"{left}{self.name}{right}")
        if self.choices:
            parts.append("one of " + ", ".join(map(str, self.choices)))
        if self.length is not None:
            parts.append(f"{self.length} values")
        return "; ".join(parts)

    def check_range(self, value: float) -> None:
        bad = (not math.isfinite(value)
               or (self.lo is not None and (value < self.lo or (self.lo_open and value == self.lo)))
               or (self.hi is not None and (value > self.hi or (self.hi_open and value == self.hi))))
        if bad:
            raise ConfigError(self.name, f"{value!r} violates {self.constraint or 'finiteness'}")

    def typed(self, value):
        """``value`` checked against the kind and constraints (ints kept, lists as lists)."""
        kind = self.kind
        if kind == DOUBLE or (kind == DOUBLE_OR_ARRAY and not _is_sequence(value)):
            if isinstance(value, bool) or not isinstance(value, (float, int)):
                raise ConfigError(self.name, f"must be a floating-point number, got {value!r}")
            value = float(value)
            self.check_range(value)
            return value
        if kind in (DOUBLE_ARRAY, DOUBLE_OR_ARRAY):
            try:
                arr = [float(x) for x in value if not isinstance(x, bool)]
            except (TypeError, ValueError):
                arr = None
            if arr is None or len(arr) != len(value) or not all(map(math.isfinite, arr)):
                raise ConfigError(self.name, f"must be a list of finite numbers, got {value!r}")
            self._check_length(arr)
            for x in arr if (self.lo is not None or self.hi is not None) else ():
                self.check_range(x)
            return arr
        if kind == INT:
            if isinstance(value, bool) or not isinstance(value, int):
                raise ConfigError(self.name, f"must be an integer, got {value!r}")
            self.check_range(value)
            return value
        if kind == BOOL:
            if not isinstance(value, bool):
                raise ConfigError(self.name, f"must be true or false, got {value!r}")
            return value
        if kind == STRING:
            if not isinstance(value, str):
                raise ConfigError(self.name, f"must be a string, got {value!r}")
            if self.choices and value not in self.choices:
                raise ConfigError(self.name, f"{value!r} is not one of {list(self.choices)}")
            return value
        # STRING_ARRAY
        if isinstance(value, str) or not all(isinstance(x, str) for x in value):
            raise ConfigError(self.name, f"must be a list of strings, got {value!r}")
        self._check_length(value)
        bad = [x for x in value if self.choices and x not in self.choices]
        if bad:
            raise ConfigError(self.name, f"{bad} not among {list(self.choices)}")
        return list(value)

    def _check_length(self, arr) -> None:
        if self.length is not None and len(arr) != self.length:
            raise ConfigError(self.name, f"needs {self.length} values, got {len(arr)}: {list(arr)}")


def _is_sequence(value) -> bool:
    return hasattr(value, "__len__") and not isinstance(value, (str, bytes))


def collect(specs: Iterable[ParamSpec], raw: dict) -> dict:
    """Typed values of ``specs`` from ``raw`` (name -> value or None), defaults filled in.

    A missing value for a REQUIRED spec raises ConfigError; None stays None for specs whose
    default is None.
    """
    out = {}
    for spec in specs:
        value = raw.get(spec.name)
        if value is None:
            if spec.default is REQUIRED:
                raise ConfigError(spec.name, f"missing: it has no default, set it "
                                  f"({spec.description})")
            out[spec.name] = spec.default
            continue
        out[spec.name] = spec.typed(value)
    return out


def reference_page(title: str, intro: str, tables: dict) -> str:
    """A Markdown page of parameter tables (docs/nodes/*.md): section title -> specs."""
    lines = [f"# {title}", "", intro.strip(), "",
             "<!-- generated by `python -m tps_shell.catalog --write`; do not edit by hand -->", ""]
    for section, specs in tables.items():
        lines += [f"## {section}", "", "| name | type | default | constraint | description |",
                  "|---|---|---|---|---|"]
        for s in specs:
            default = "**required**" if s.default is REQUIRED else _md(repr(s.default))
            lines.append(f"| `{s.name}` | {s.kind} | {default} | {_md(s.constraint)} | "
                         f"{_md(s.description)} |")
        lines.append("")
    return "\n".join(lines)


def _md(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


# -- command-line tools (bag_record, bag_replay): the same specs as options -----------------
_CLI_TYPE = {DOUBLE: float, INT: int, STRING: str}


def option(spec: ParamSpec) -> str:
    """The command-line option of a spec: wait_for_subscribers -> --wait-for-subscribers."""
    return "--" + spec.name.replace("_", "-")


def _dest(spec: ParamSpec) -> str:
    """The argparse attribute of a spec's option."""
    return spec.name.replace(".", "_")


def add_options(parser, specs: Iterable[ParamSpec]) -> None:
    """Add one argparse option per spec (a flag for BOOL); values are checked by
    :func:`parse_options`, so the message and exit code are those of a bad parameter."""
    for spec in specs:
        shown = "required" if spec.default is REQUIRED else f"default {spec.default!r}"
        help_ = f"{spec.description} ({shown}{'; ' + spec.constraint if spec.constraint else ''})"
        dest = _dest(spec)
        if spec.kind == BOOL:
            parser.add_argument(option(spec), dest=dest, action="store_true", default=None, help=help_)
        elif spec.kind in _CLI_TYPE:
            parser.add_argument(option(spec), dest=dest, type=_CLI_TYPE[spec.kind], default=None,
                                help=help_, choices=spec.choices or None)
        else:
            raise ValueError(f"{spec.name}: kind {spec.kind} has no command-line form")


def parse_options(parser, args, specs: Iterable[ParamSpec]) -> dict:
    """Typed option values of ``args`` (argparse Namespace) by spec name; a bad value ends
    the program through ``parser.error`` (exit code 2) with the ConfigError's message."""
    specs = tuple(specs)
    try:
        return collect(specs, {s.name: getattr(args, _dest(s)) for s in specs})
    except ConfigError as err:
        parser.error(str(err))
