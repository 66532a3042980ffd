"""tps_controller parameters without ROS: the YAML files are valid, every bad or missing value
is refused with the parameter's name, and the core objects are built with the given values."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from support.controller_ros import QUAD_YAML, yaml_params
from tps_control import trajectories
from tps_control.double_integrator import BoundedDoubleIntegrator
from tps_control.app.config import (COMMON_PARAMS, REQUIRED, ConfigError, default_body_frame,
                                     load_config)
from tps_control.app.systems import REGISTRY, adapter_class

CONFIG_DIR = Path(__file__).resolve().parents[2] / 'config'


def _with(**changes):
    raw = yaml_params()
    for k, v in changes.items():
        raw[k.replace('__', '.')] = v
    return raw


def test_quadrotor_yaml_is_the_iris_circle():
    cfg = load_config(yaml_params(), namespace='/uav1')
    assert cfg.system == 'quadrotor' and cfg.rate_hz == 200.0
    assert cfg.values['mass'] == 1.442
    assert cfg.body_frame == 'uav1/base_link'
    traj = cfg.trajectory()
    assert isinstance(traj, trajectories.Circle)
    # 1 m radius, 10 s period, 1 m altitude: p(0) = (1, 0, 1), p(2.5 s) = (0, 1, 1)
    np.testing.assert_allclose(traj.sample(0.0).pos, (1.0, 0.0, 1.0), atol=1e-12)
    np.testing.assert_allclose(traj.sample(2.5).pos, (0.0, 1.0, 1.0), atol=1e-12)
    np.testing.assert_allclose(traj.sample(10.0).pos, (1.0, 0.0, 1.0), atol=1e-12)


@pytest.mark.parametrize('path', sorted(CONFIG_DIR.glob('controller_*.yaml')), ids=lambda p: p.name)
def test_every_controller_yaml_is_valid(path):
    raw = yaml_params(path)
    cls = adapter_class(raw['system'])
    cfg = load_config(raw, cls.params, namespace='/uav1')
    cls(cfg)  # the adapter accepts it (level, its own parameters)


def test_gains_reach_the_core():
    raw = _with(v_theta=20.0, k_theta=2.0, v_omega=10.0, k_omega=3.0, di_u_inf=0.5, di_k=2.0,
                eps=1.5, alpha=2.0)
    tps = load_config(raw).tps()
    assert (tps.k_theta, tps.v_omega, tps.k_omega) == (2.0, 10.0, 3.0)
    assert tps.V_theta.v_theta == 20.0 and tps.V_theta.eps == 1.5 and tps.V_theta.alpha == 2.0
    assert math.isclose(tps.di.u_inf, 0.5, rel_tol=1e-12) and tps.di.k == 2.0


def test_example_221_bound_reproduces_the_default_law():
    tps = load_config(yaml_params()).tps()
    ref = BoundedDoubleIntegrator()
    for p, v in ((0.3, -0.2), (2.0, 1.5), (-4.0, 3.0)):
        assert tps.di.axis_jet(p, v) == ref.axis_jet(p, v)
    assert math.isinf(tps.V_theta.eps)  # eps = 0 in the YAML: linear V_theta


def test_body_frame_default_and_override():
    assert default_body_frame('/uav1') == 'uav1/base_link'
    assert default_body_frame('/') == 'base_link'
    assert load_config(_with(body_frame='iris/base_link'), namespace='/uav1').body_frame == 'iris/base_link'


REQUIRED_NAMES = [s.name for s in COMMON_PARAMS if s.default is REQUIRED and s.name != 'system']


@pytest.mark.parametrize('name', REQUIRED_NAMES + ['trajectory.type', 'trajectory.center',
                                                   'trajectory.radius', 'trajectory.period'])
def test_missing_parameter_is_named(name):
    raw = yaml_params()
    raw.pop(name)
    with pytest.raises(ConfigError) as err:
        load_config(raw)
    assert err.value.name == name
    assert f"parameter '{name}'" in str(err.value) and 'missing' in str(err.value)


@pytest.mark.parametrize('changes, name, words', [
    (dict(output_level='attitude'), 'output_level', 'not one of'),
    (dict(trigger='mocap'), 'trigger', "not one of ['timer', 'odometry']"),
    (dict(rate_hz=0.0), 'rate_hz', '0.0 < rate_hz'),
    (dict(rate_hz=-5.0), 'rate_hz', 'violates'),
    (dict(mass=-1.0), 'mass', 'violates'),
    (dict(mass='heavy'), 'mass', 'floating-point'),
    (dict(inertia=[1.0, -1.0, 1.0]), 'inertia', 'positive definite'),
    (dict(inertia=[1.0, 1.0, 1.0, 1.0]), 'inertia', '3 (diagonal) or 9'),
    (dict(thrust_min=20.0, thrust_max=10.0), 'thrust_max', 'must exceed thrust_min'),
    (dict(thrust_max=12.0), 'thrust_max', 'hover thrust'),
    (dict(max_tilt_rad=2.0), 'max_tilt_rad', 'violates'),
    (dict(geofence_min=[-2.5, 3.0, -0.1]), 'geofence_max', 'y:'),
    (dict(geofence_max=[2.5, 2.5]), 'geofence_max', '3 numbers'),
    (dict(odom_timeout_s=0.0), 'odom_timeout_s', 'violates'),
    (dict(di_u_inf=9.81), 'di_u_inf', 'Definition 2.2.4'),
    (dict(eps=2.5), 'eps', 'violates'),
    (dict(tracking_lost_topics=[]), 'tracking_lost_topics', 'at least one'),
    (dict(land_z=-1.0), 'land_z', 'geofence'),
    (dict(trajectory__type='spiral'), 'trajectory.type', 'not one of'),
    (dict(trajectory__size=1.0), 'trajectory.size', "not a field of trajectory type 'circle'"),
    (dict(trajectory__radius=-1.0), 'trajectory.radius', 'positive'),
    (dict(trajectory__period=0.0), 'trajectory.period', 'non-zero'),
    (dict(trajectory__radius=3.0), 'trajectory', 'leaves the geofence'),
    (dict(trajectory__center=[0.0, 0.0]), 'trajectory.center', '3 finite numbers'),
])
def test_invalid_parameter_is_named(changes, name, words):
    raw = _with(**changes)
    with pytest.raises(ConfigError) as err:
        load_config(raw)
    assert err.value.name == name, str(err.value)
    assert words in str(err.value)


def test_waypoints_points_are_triples():
    raw = {k: v for k, v in yaml_params().items() if not k.startswith('trajectory.')}
    raw.update({'trajectory.type': 'waypoints', 'trajectory.points': [0, 0, 1, 1, 0, 1.0],
                'trajectory.durations': [4.0]})
    traj = load_config(raw).trajectory()
    np.testing.assert_allclose(traj.sample(4.0).pos, (1.0, 0.0, 1.0))
    raw['trajectory.points'] = [0, 0, 1, 1, 0]
    with pytest.raises(ConfigError, match="'trajectory.points'.*3 numbers per point"):
        load_config(raw)


def test_unknown_system_is_named():
    with pytest.raises(ConfigError) as err:
        adapter_class('hexacopter')
    assert err.value.name == 'system' and 'quadrotor' in str(err.value)
    assert 'quadrotor' in REGISTRY


@pytest.mark.parametrize('changes, name, words', [
    (dict(sat_k_p=[1.0, 2.0]), 'sat_k_p', '3 numbers'),
    (dict(sat_k_v=[1.0, -1.0, 1.0]), 'sat_k_v', 'positive'),
    (dict(sat_sigma_i_z=0.0), 'sat_sigma_i_z', 'violates'),
    (dict(thrust_max=15.0), 'thrust_max', '(mass + load_mass) * gravity = 15.57 N'),
    (dict(load_mass=None), 'load_mass', 'missing'),
])
def test_saturated_load_parameters_are_named(changes, name, words):
    raw = yaml_params(CONFIG_DIR / 'controller_slung_load_saturated.yaml')
    raw.update(changes)
    cls = adapter_class('slung_load_saturated')
    with pytest.raises(ConfigError) as err:
        cls(load_config(raw, cls.params))
    assert err.value.name == name and words in str(err.value), str(err.value)
