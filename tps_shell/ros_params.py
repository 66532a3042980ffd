"""Declaring a node's parameter table with rclpy: the one place nodes touch ROS parameters."""
from __future__ import annotations

from typing import Iterable

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import ParameterException
from rclpy.parameter import Parameter

from tps_shell.params import (BOOL, DOUBLE, DOUBLE_ARRAY, DOUBLE_OR_ARRAY, INT, REQUIRED, STRING,
                              STRING_ARRAY, ConfigError, ParamSpec, collect)

_T = Parameter.Type
_ROS_TYPE = {DOUBLE: _T.DOUBLE, INT: _T.INTEGER, BOOL: _T.BOOL, STRING: _T.STRING,
             DOUBLE_ARRAY: _T.DOUBLE_ARRAY, STRING_ARRAY: _T.STRING_ARRAY}


def declare(node, specs: Iterable[ParamSpec]) -> dict:
    """Declare every spec on ``node``; name -> value as given (None: unset, no default).

    A value of the wrong ROS type or outside a descriptor range raises ConfigError naming
    the parameter. The values are not yet checked against the specs: see :func:`load`.
    """
    return {spec.name: _declare_one(node, spec) for spec in specs}


def load(node, specs: Iterable[ParamSpec]) -> dict:
    """:func:`declare`, then tps_shell.params.collect: typed, checked, defaults filled in."""
    specs = tuple(specs)
    return collect(specs, declare(node, specs))


def _declare_one(node, spec: ParamSpec):
    # read_only: values are used at start-up only; a later set must fail, not be ignored
    desc = ParameterDescriptor(description=spec.description,
                               additional_constraints=spec.constraint, read_only=True)
    if spec.kind == DOUBLE_OR_ARRAY:
        desc.dynamic_typing = True
    elif spec.kind == DOUBLE and spec.lo is not None and spec.hi is not None:
        desc.floating_point_range = [FloatingPointRange(
            from_value=float(spec.lo), to_value=float(spec.hi), step=0.0)]
    elif spec.kind == INT and spec.lo is not None and spec.hi is not None:
        desc.integer_range = [IntegerRange(from_value=int(spec.lo), to_value=int(spec.hi), step=1)]
    try:
        if spec.kind == DOUBLE_OR_ARRAY:
            param = node.declare_parameter(spec.name, None, desc)
        elif spec.default is REQUIRED or spec.default is None:  # typed, unset unless given
            param = node.declare_parameter(spec.name, _ROS_TYPE[spec.kind], desc)
        else:
            param = node.declare_parameter(spec.name, _ros_default(spec), desc)
    except ParameterException as err:
        reason = str(err)
        if reason.endswith(f": {spec.name}"):  # rclpy appends the name again
            reason = reason[:-len(spec.name) - 2]
        raise ConfigError(spec.name, reason) from None
    value = param.value
    if hasattr(value, "__len__") and not isinstance(value, str):
        value = list(value)
    return value


def _ros_default(spec: ParamSpec):
    """The default in the ROS type of the spec (1 -> 1.0 for a double, [] typed by kind)."""
    if spec.kind == DOUBLE:
        return float(spec.default)
    if spec.kind == DOUBLE_ARRAY:
        return [float(x) for x in spec.default] if spec.default else Parameter.Type.DOUBLE_ARRAY
    if spec.kind == STRING_ARRAY and not spec.default:
        return Parameter.Type.STRING_ARRAY
    return spec.default
