"""Parameters of the ``mocap_ingest`` node and their cross-checks (no rclpy).

The node declares :data:`SPECS` (tps_shell.ros_params.load) plus one
:func:`body_offset_spec` per body; :func:`check` validates what one spec cannot say alone
and returns the parsed values. Problems raise tps_shell.params.ConfigError naming the
parameter.
"""
from __future__ import annotations

from tps_shell.params import DOUBLE, DOUBLE_ARRAY, INT, STRING, STRING_ARRAY, ConfigError, ParamSpec
from tps_sim_bridge.mocap.frames import UP_AXES

SOURCES = ('topic', 'qualisys', 'libmotioncapture')

SPECS = (
    ParamSpec('latency_s', DOUBLE, 'subtracted from the stamp: topic = driver stamps at receipt; '
              'libmotioncapture = receipt-to-capture latency; qualisys = minimum QTM->node delay',
              0.0, 0.0, 1.0),
    ParamSpec('stale_timeout_s', DOUBLE, 'a body with no accepted frame for this long is stale',
              0.1, 0.0, 10.0, lo_open=True),
    ParamSpec('max_speed', DOUBLE, 'jump limit: fastest physically possible speed (m/s)',
              10.0, 0.0, 1000.0, lo_open=True),
    ParamSpec('max_angular_rate', DOUBLE, 'jump limit: fastest rotation (rad/s)',
              20.0, 0.0, 1000.0, lo_open=True),
    ParamSpec('position_jump_tolerance_m', DOUBLE, 'added to max_speed*dt (noise allowance, m)',
              0.01, 0.0, 10.0, lo_open=True),
    ParamSpec('attitude_jump_tolerance_rad', DOUBLE, 'added to max_angular_rate*dt (rad)',
              0.05, 0.0, 3.2, lo_open=True),
    ParamSpec('future_tolerance_s', DOUBLE, 'stamps later than now + this are dropped (s)',
              0.05, 0.0, 10.0, lo_open=True),
    ParamSpec('max_age_s', DOUBLE, 'frames older than this on arrival are dropped (s)',
              0.5, 0.0, 3600.0, lo_open=True),
    ParamSpec('quaternion_norm_tolerance', DOUBLE, 'max | |q| - 1 |, else the frame is dropped',
              0.01, 0.0, 0.5, lo_open=True),
    ParamSpec('position_noise_m', DOUBLE, 'filter: std of measured position (m)',
              0.0005, 0.0, 1.0, lo_open=True),
    ParamSpec('jerk_psd', DOUBLE, 'filter: white-jerk PSD (m^2/s^5); larger = less lag, more '
              'noise', 1000.0, 0.0, 1000000000.0, lo_open=True),
    ParamSpec('attitude_noise_rad', DOUBLE, 'filter: std of measured attitude per axis (rad)',
              0.002, 0.0, 1.0, lo_open=True),
    ParamSpec('angular_jerk_psd', DOUBLE, 'filter: angular white-jerk PSD (rad^2/s^5)',
              1000.0, 0.0, 1000000000.0, lo_open=True),
    ParamSpec('diagnostics_period_s', DOUBLE, 'diagnostics publication period (s)',
              1.0, 0.0, 3600.0, lo_open=True),
    ParamSpec('tracking_lost_period_s', DOUBLE, 'tracking_lost re-publication period (s)',
              1.0, 0.0, 3600.0, lo_open=True),
    ParamSpec('unknown_scan_period_s', DOUBLE, 'topic source: period of the scan for pose topics '
              'of bodies not in bodies (s)', 5.0, 0.0, 3600.0, lo_open=True),
    ParamSpec('reconnect_period_s', DOUBLE, 'qualisys/libmotioncapture: retry period (s)',
              1.0, 0.0, 3600.0, lo_open=True),
    ParamSpec('recovery_frames', INT, 'consecutive accepted frames before a body counts as '
              'tracked', 10, 1, 100000),
    ParamSpec('qualisys.port', INT, 'QTM RT port (22223: little-endian protocol)',
              22223, 1, 65535),
    ParamSpec('source', STRING, 'topic | qualisys | libmotioncapture', 'topic', choices=SOURCES),
    ParamSpec('input_topic_format', STRING, 'topic source: PoseStamped topic per body, {body} = '
              'the body name', '/mocap/{body}/pose'),
    ParamSpec('world_frame_id', STRING, 'header.frame_id of the odometry (world ENU)', 'world'),
    ParamSpec('up_axis', STRING, "vertical axis of the mocap world: 'z' or 'y' (Y-up systems)",
              'z', choices=UP_AXES),
    ParamSpec('qualisys.host', STRING, 'address of the computer running QTM', '127.0.0.1'),
    ParamSpec('qualisys.version', STRING, 'RT protocol version requested from QTM', '1.25'),
    ParamSpec('qualisys.frames', STRING, "QTM StreamFrames rate: 'allframes', 'frequency:n', "
              "'frequencydivisor:n'", 'allframes'),
    ParamSpec('libmotioncapture.type', STRING, 'libmotioncapture backend: vicon, optitrack, '
              'qualisys, vrpn, nokov, mock, ...', 'mock'),
    ParamSpec('world_rotation_rpy', DOUBLE_ARRAY, 'fixed rotation mocap(after up_axis)->world, '
              'roll pitch yaw (rad, R = Rz Ry Rx)', [0.0, 0.0, 0.0], length=3),
    ParamSpec('world_offset', DOUBLE_ARRAY, 'world position of the mocap origin (m)',
              [0.0, 0.0, 0.0], length=3),
    ParamSpec('bodies', STRING_ARRAY, 'rigid-body names as the mocap system names them (required)',
              []),
    ParamSpec('output_namespaces', STRING_ARRAY, 'output namespace per body (same length as '
              'bodies; empty = body names)', []),
    ParamSpec('libmotioncapture.options', STRING_ARRAY, "libmotioncapture options as 'key=value' "
              "(hostname=..., rigid_bodies=...)", []),
)


def body_offset_spec(body: str) -> ParamSpec:
    return ParamSpec(f'body_offset.{body}', DOUBLE_ARRAY, f'base_link pose in the rigid body '
                     f'{body!r}: [x, y, z (m), roll, pitch, yaw (rad)]', [0.0] * 6, length=6)


def check(p: dict) -> dict:
    """The cross-parameter checks; ``p`` from collect(SPECS, ...), returned completed."""
    bodies = p['bodies']
    if not bodies:
        raise ConfigError('bodies', 'missing or empty: name at least one rigid body')
    if len(set(bodies)) != len(bodies) or not all(b.strip() == b and b for b in bodies):
        raise ConfigError('bodies', f'names must be unique, non-empty, without '
                          f'surrounding spaces: {bodies}')
    p['output_namespaces'] = p['output_namespaces'] or list(bodies)
    if len(p['output_namespaces']) != len(bodies):
        raise ConfigError('output_namespaces', f"{len(p['output_namespaces'])} "
                          f'entries for {len(bodies)} bodies')
    if p['source'] == 'topic' and '{body}' not in p['input_topic_format']:
        raise ConfigError('input_topic_format', "must contain '{body}'")
    opts = {}
    for kv in p['libmotioncapture.options']:
        if kv == '':
            continue
        k, sep, v = kv.partition('=')
        if not sep or not k:
            raise ConfigError('libmotioncapture.options', f"{kv!r} is not 'key=value'")
        opts[k] = v
    p['libmotioncapture.options'] = opts
    return p
