"""Pass criteria of a scenario, evaluated on the flight report and the mission (no rclpy).

Two forms, written as strings in the scenario's ``pass_criteria``:

* ``<path> <op> <value>``, op one of ``< <= > >= == !=``, value a number or true/false;
  ``path`` is dotted into the metrics dict: flight_report's summary.json (e.g.
  ``vehicles./uav1.tracking_error.rms_m``, ``dropped.stream_gaps./uav1/odom.gaps``) plus the
  runner's ``mission.*`` (``mission.completed``, ``mission.failsafe_land``,
  ``mission.final_altitude_m``, ... see tps_sim_bridge.sitl.mission). Keys may contain '/'
  but not '.'; list items are addressed by index (``...final_b_hat.0``).
* ``event ~ <text>``: some event of the report (summary.json ``events``) contains <text>.

A path that is missing or null fails its criterion with a message saying so (never a
silent pass).
"""
from __future__ import annotations

import math
import operator
import re
from dataclasses import dataclass

OPS = {'<': operator.lt, '<=': operator.le, '>': operator.gt, '>=': operator.ge,
       '==': operator.eq, '!=': operator.ne}
_CMP = re.compile(r'^\s*(\S+)\s*(<=|>=|==|!=|<|>)\s*(\S+)\s*$')
_EVENT = re.compile(r'^\s*event\s*~\s*(.+?)\s*$')


@dataclass(frozen=True)
class Criterion:
    text: str
    path: str | None = None      # comparison
    op: str | None = None
    value: float | bool | None = None
    event: str | None = None     # event ~ text


@dataclass(frozen=True)
class Outcome:
    criterion: Criterion
    passed: bool
    actual: object
    message: str


def parse(text) -> Criterion:
    if not isinstance(text, str):
        raise ValueError(f"must be a string like 'vehicles./uav1.tracking_error.rms_m < 0.05', got {text!r}")
    m = _EVENT.match(text)
    if m:
        return Criterion(text, event=m.group(1))
    m = _CMP.match(text)
    if not m:
        raise ValueError(f"{text!r} is neither '<path> <op> <value>' (op in {' '.join(OPS)}) "
                         "nor 'event ~ <text>'")
    path, op, raw = m.groups()
    if raw in ('true', 'false'):
        value = raw == 'true'
        if op not in ('==', '!='):
            raise ValueError(f'{text!r}: true/false compare only with == or !=')
    else:
        try:
            value = float(raw)
        except ValueError:
            raise ValueError(f'{text!r}: {raw!r} is not a number or true/false') from None
        if not math.isfinite(value):
            raise ValueError(f'{text!r}: {raw!r} is not finite')
    return Criterion(text, path=path, op=op, value=value)


def lookup(metrics: dict, path: str):
    """metrics[a][b]... for path 'a.b...'; KeyError naming the first missing part."""
    node = metrics
    done = []
    for part in path.split('.'):
        if isinstance(node, list):
            try:
                node = node[int(part)]
            except (ValueError, IndexError):
                raise KeyError(f"{'.'.join(done) or 'top'} has no item {part!r}") from None
        elif isinstance(node, dict) and part in node:
            node = node[part]
        else:
            keys = sorted(node) if isinstance(node, dict) else []
            raise KeyError(f"{'.'.join(done) or 'top level'} has no {part!r}"
                           + (f" (has: {', '.join(keys[:12])})" if keys else ''))
        done.append(part)
    return node


def evaluate(c: Criterion, metrics: dict) -> Outcome:
    if c.event is not None:
        hits = [e for e in metrics.get('events') or [] if c.event in str(e.get('text', ''))]
        return Outcome(c, bool(hits), len(hits),
                       f'{len(hits)} event(s) contain {c.event!r}' + (f": first at {hits[0]['t']:.2f} s "
                                                                      f"on {hits[0].get('topic')}" if hits else ''))
    try:
        actual = lookup(metrics, c.path)
    except KeyError as e:
        return Outcome(c, False, None, f'not in the metrics: {e.args[0]}')
    if actual is None:
        return Outcome(c, False, None, f'{c.path} is null (not measurable from this flight)')
    if isinstance(c.value, bool):
        if not isinstance(actual, bool):
            return Outcome(c, False, actual, f'{c.path} = {actual!r} is not true/false')
    elif isinstance(actual, bool) or not isinstance(actual, (int, float)):
        return Outcome(c, False, actual, f'{c.path} = {actual!r} is not a number')
    ok = OPS[c.op](actual, c.value)
    return Outcome(c, bool(ok), actual, f'{c.path} = {actual!r}')


def evaluate_all(criteria, metrics: dict) -> list:
    return [evaluate(c, metrics) for c in criteria]
