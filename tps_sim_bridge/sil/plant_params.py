"""Parameters of the ``sil_plant`` node and their cross-checks (no rclpy).

:func:`specs` is the whole table: the fixed entries of :data:`SPECS`, then one
``ardupilot.<NAME>`` per emulated ArduPilot parameter (its initial value) and one
``telemetry.<message>_hz`` per telemetry stream. :func:`check` validates what one spec
cannot say alone and parses the occlusion and push lists; problems raise
tps_shell.params.ConfigError naming the parameter.
"""
from __future__ import annotations

from tps_shell.params import BOOL, DOUBLE, DOUBLE_ARRAY, INT, STRING, STRING_ARRAY, ConfigError, ParamSpec
from tps_sim_bridge.autopilot.copter import PARAM_SPECS
from tps_sim_bridge.autopilot.inner_loops import ATTITUDE_MODELS
from tps_sim_bridge.autopilot.telemetry import DEFAULT_RATES_HZ
from tps_sim_bridge.plant.realism import parse_push
from tps_sim_bridge.plant.quadrotor_manipulator import REACTIONS
from tps_sim_bridge.plant.world import KINDS, VEHICLES_PER_KIND
from tps_sim_bridge.sil.simulated_mocap import parse_occlusion

SPECS = (
    ParamSpec('real_time_factor', DOUBLE, 'sim seconds per wall second (0 = as fast as possible)',
              1.0, 0.0, 1000.0),
    ParamSpec('clock_rate_hz', DOUBLE, '/clock publication rate in sim time (Hz); every node '
              'takes each one', 100.0, 1.0, 20000.0),
    ParamSpec('initial_time_s', DOUBLE, 'sim time at start (s); > 0 so no stamp is the "unset" '
              'zero', 1.0, 0.0, 1000000000.0),
    ParamSpec('vehicle.mass', DOUBLE, 'vehicle mass (kg)', 1.442, 0.01, 1000.0),
    ParamSpec('vehicle.thrust_max', DOUBLE, 'collective thrust at full throttle (N)',
              28.29, 0.01, 100000.0),
    ParamSpec('vehicle.thrust_expo', DOUBLE, "the motors' true thrust-curve expo (ArduPilot "
              'model)', 0.65, -1.0, 1.0),
    ParamSpec('vehicle.initial_yaw', DOUBLE, 'initial heading (rad, ENU)',
              0.0, -3.141592653589793, 3.141592653589793),
    ParamSpec('inner.rate_imax', DOUBLE, 'rate integrator limit (rad/s^2)',
              20.0, 0.0, 10000.0, lo_open=True),
    ParamSpec('inner.k_theta_bar', DOUBLE, 'first-order attitude model gain of (2.5.26) (1/s)',
              5.0, 0.0, 1000.0, lo_open=True),
    ParamSpec('mavlink.ext_nav_timeout_s', DOUBLE, 'external nav counts as healthy this long '
              'after a sample (s)', 0.3, 0.0, 10.0, lo_open=True),
    ParamSpec('mocap.rate_hz', DOUBLE, 'capture rate (Hz)', 200.0, 100.0, 500.0),
    ParamSpec('mocap.latency_s', DOUBLE, 'mean capture-to-publication latency (s)',
              0.005, 0.0, 1.0),
    ParamSpec('mocap.jitter_s', DOUBLE, 'std of the latency (s)', 0.0005, 0.0, 1.0),
    ParamSpec('mocap.position_noise_m', DOUBLE, 'position noise std per axis (m)',
              0.0005, 0.0, 1.0),
    ParamSpec('mocap.attitude_noise_rad', DOUBLE, 'attitude noise std per body axis (rad)',
              0.002, 0.0, 1.0),
    ParamSpec('mocap.dropout_prob', DOUBLE, 'probability a body is missing from a frame',
              0.0, 0.0, 1.0),
    ParamSpec('battery.voltage_v', DOUBLE, 'battery voltage reported (V)',
              16.0, 0.0, 100.0, lo_open=True),
    ParamSpec('battery.capacity_mah', DOUBLE, 'battery capacity (mAh)',
              5000.0, 0.0, 1000000.0, lo_open=True),
    ParamSpec('battery.hover_current_a', DOUBLE, 'current at hover thrust (A)',
              15.0, 0.0, 10000.0),
    ParamSpec('load.mass', DOUBLE, "load mass (kg), system 'slung_load'",
              0.144, 0.0001, 100.0),
    ParamSpec('load.cable_length', DOUBLE, "cable length (m), system 'slung_load'",
              0.5, 0.01, 100.0),
    ParamSpec('realism.motor_time_constant', DOUBLE, 'first-order motor lag on thrust and torque '
              '(s; 0 = none)', 0.0, 0.0, 1.0),
    ParamSpec('realism.thrust_disturbance', DOUBLE, 'constant thrust disturbance b along body z '
              '(N; may be < 0)', 0.0, -100.0, 100.0),
    ParamSpec('realism.wind_drag', DOUBLE, 'drag coefficient of the vehicle for wind (N s/m; 0 = '
              'no wind)', 0.0, 0.0, 100.0),
    ParamSpec('lock_step.delay_s', DOUBLE, 'lock-step: mocap capture -> setpoint applied (sim s)',
              0.01, 0.0, 1.0, lo_open=True),
    ParamSpec('lock_step.lead_s', DOUBLE, 'lock-step: how far past an unanswered frame the plant '
              "runs while no setpoints flow (sim s; above the bridge's external-nav period)",
              0.05, 0.0, 10.0, lo_open=True),
    ParamSpec('lock_step.timeout_s', DOUBLE, 'lock-step: wall seconds to wait for the chain '
              'before going on (counted)', 0.5, 0.0, 60.0, lo_open=True),
    ParamSpec('physics_rate_hz', INT, 'fixed physics step rate (Hz)', 1200, 1000, 20000),
    ParamSpec('autopilot_rate_hz', INT, 'autopilot loop rate; must divide physics_rate_hz (Hz)',
              400, 50, 4000),
    ParamSpec('seed', INT, 'random seed (mocap noise, dropouts, jitter)', 0, 0, 2147483647),
    ParamSpec('mavlink.tcp_port', INT, 'MAVLink TCP server port (0 = any free port, printed)',
              5760, 0, 65535),
    ParamSpec('mavlink.sysid', INT, 'MAVLink system id', 1, 1, 255),
    ParamSpec('mavlink.compid', INT, 'MAVLink component id', 1, 1, 255),
    ParamSpec('backend', STRING, "physics engine: 'model' (thesis models) or another registered "
              'backend', 'model'),
    ParamSpec('system', STRING, "vehicle kind of every vehicle: 'quadrotor', 'slung_load', "
              "'attitude_stand' (on a ball joint at its centre of mass), 'two_quad_load' (vehicles "
              "in pairs on one load; load.* for both cables) or 'manipulator' (a rigid bar on a ball "
              "joint at the centre of mass with an end mass, thesis 2.6; manipulator.*)", 'quadrotor',
              choices=KINDS),
    ParamSpec('vehicle_name', STRING, 'name of the vehicle body (mocap/ground-truth topics)',
              'uav1'),
    ParamSpec('world_frame_id', STRING, 'frame of poses and odometry (world ENU)', 'world'),
    ParamSpec('mocap.topic_format', STRING, 'PoseStamped topic per body; {body} = name',
              '/mocap/{body}/pose'),
    ParamSpec('ground_truth_topic_format', STRING, 'Odometry topic per body',
              '/{body}/ground_truth'),
    ParamSpec('mavlink.tcp_host', STRING, 'address the MAVLink TCP server binds', '127.0.0.1'),
    ParamSpec('mavlink.udp_out', STRING, "optional 'host:port' ground-station UDP link ('' = "
              'none)', ''),
    ParamSpec('inner.attitude_model', STRING, "attitude loop: 'pid' or 'first_order' ((2.5.26))",
              'pid', choices=ATTITUDE_MODELS),
    ParamSpec('lock_step.enabled', BOOL, 'lock-step with the node chain '
              '(tps_sim_bridge.sil.lockstep): the plant waits for the setpoint of each mocap '
              'frame and applies it at capture + lock_step.delay_s', False),
    ParamSpec('mavlink.require_external_nav', BOOL, 'arming/position need EK3_SRC1_POSXY=6 and '
              'fresh VISION_POSITION_ESTIMATE/ODOMETRY', True),
    ParamSpec('realism.battery_sag', BOOL, 'a sagging LiPo (plant.realism.BatteryParams, '
              'battery.capacity_mah) scales thrust and is reported', False),
    ParamSpec('vehicle.inertia', DOUBLE_ARRAY, 'principal inertia (kg m^2)',
              [0.0347563, 0.0458929, 0.0977], length=3),
    ParamSpec('vehicle.torque_max', DOUBLE_ARRAY, 'body torque limits (N m)',
              [2.0, 2.0, 0.5], length=3),
    ParamSpec('vehicle.initial_position', DOUBLE_ARRAY, 'initial position (m, ENU)',
              [0.0, 0.0, 0.0], length=3),
    ParamSpec('inner.ang_p', DOUBLE_ARRAY, 'attitude P gains (rad/s per rad), like ATC_ANG_*_P',
              [4.5, 4.5, 4.5], length=3),
    ParamSpec('inner.rate_p', DOUBLE_ARRAY, 'rate loop P (1/s)', [25.0, 25.0, 10.0], length=3),
    ParamSpec('inner.rate_i', DOUBLE_ARRAY, 'rate loop I (1/s^2)', [10.0, 10.0, 2.0], length=3),
    ParamSpec('inner.rate_d', DOUBLE_ARRAY, 'rate loop D (-)', [0.0, 0.0, 0.0], length=3),
    ParamSpec('inner.rate_max', DOUBLE_ARRAY, 'body-rate limits (rad/s)',
              [6.0, 6.0, 3.0], length=3),
    ParamSpec('load.initial_offset', DOUBLE_ARRAY, 'load start relative to the vehicle (m, ENU); '
              'inside L = slack', [0.0, 0.0, 0.0], length=3),
    ParamSpec('realism.wind_mean', DOUBLE_ARRAY, 'mean wind velocity (m/s, world ENU): '
              'pushes through realism.wind_drag and sets the air rotor drag sees',
              [0.0, 0.0, 0.0], length=3),
    ParamSpec('realism.rotor_drag', DOUBLE_ARRAY, 'rotor drag per unit mass (d_x, d_y, d_z) at '
              'hover thrust (1/s, body axes; H-force scales with thrust: plant.aero); IRIS about '
              '(0.14, 0.14, 0.05); 0 = none', [0.0, 0.0, 0.0], length=3),
    ParamSpec('mocap.occlusions', STRING_ARRAY, "occlusion windows 'body t_start t_end' (sim s; "
              "body '*' = all)", []),
    ParamSpec('vehicle_names', STRING_ARRAY, 'the vehicles of the world, several in one plant '
              '([] = the one vehicle_name). Vehicle i listens on mavlink.tcp_port + 10 i (0: a free '
              'port each) with system id mavlink.sysid + i, as ArduPilot SITL -I i does; a load is '
              "'load' when the world holds one, else '<vehicle>_load'", []),
    ParamSpec('vehicle.initial_attitudes', DOUBLE_ARRAY, 'initial roll pitch yaw per vehicle of '
              'vehicle_names (rad, R = Rz(yaw) Ry(pitch) Rx(roll), ENU/FLU; [] = level at '
              'vehicle.initial_yaw); a tilted vehicle on the ground is refused by the physics, on a '
              'stand it is the start of an attitude experiment', []),
    ParamSpec('torque_topic_format', STRING, "the plant's torque input: geometry_msgs/WrenchStamped "
              "per vehicle ({vehicle} = its name; torque = body torque N m FLU, stamp = the mocap "
              "frame it answers), replacing the emulated inner loops' torque while fresh -- for "
              "stands and torque laws, not ArduPilot (which has no torque input); '' = none", ''),
    ParamSpec('torque_timeout_s', DOUBLE, 'a torque on the torque input counts this long after its '
              'stamp (sim s)', 0.2, 1e-3, 10.0),
    ParamSpec('manipulator.length', DOUBLE, "system 'manipulator': bar length L, joint at the "
              'centre of mass to the end mass (m); the landing gear is taller (the bar hangs free '
              'on the ground)', 0.35, 0.01, 10.0),
    ParamSpec('manipulator.load_mass', DOUBLE, "system 'manipulator': the end mass m (kg, load and "
              'bar lumped), at start', 0.35, 0.0001, 100.0),
    ParamSpec('manipulator.initial_direction', DOUBLE_ARRAY, "system 'manipulator': the bar's "
              'direction n at start, end mass -> vehicle (world ENU, normalised); [0, 0, 1] hangs '
              'straight down', [0.0, 0.0, 1.0], length=3),
    ParamSpec('manipulator.joint_torque_max', DOUBLE, "system 'manipulator': the joint motor's "
              'limit on |joint torque| (N m)', 5.0, 0.0, 1000.0, lo_open=True),
    ParamSpec('manipulator.reaction', STRING, "system 'manipulator': who takes the reaction of the "
              "manipulator torque: 'vehicle' (a motor in the joint: -tau on the vehicle's rotation, "
              "which ArduPilot's rate loop must reject) or 'none' (an actuator riding the bar and a "
              "passive ball joint: the thesis's assumption that the vehicle's rotation is undisturbed)",
              'vehicle', choices=REACTIONS),
    ParamSpec('joint_torque_topic_format', STRING, "system 'manipulator': the plant's joint-torque "
              "input, geometry_msgs/WrenchStamped per vehicle ({vehicle} = its name; torque = the "
              'torque of the joint on the bar, N m world ENU, its part along the bar dropped; stamp = '
              'the mocap frame it answers; ArduPilot has no such output); zero once older than '
              "joint_torque_timeout_s; '' = none", '/{vehicle}/joint_torque'),
    ParamSpec('joint_torque_timeout_s', DOUBLE, 'a joint torque counts this long after its stamp '
              '(sim s); then the joint is limp (zero torque)', 0.1, 1e-3, 10.0),
    ParamSpec('load_mass_topic_format', STRING, "system 'manipulator': the end mass at run time, "
              'std_msgs/Float64 per vehicle (kg; a grasp when heavier -- the object at rest joins '
              "the end -- a release when lighter), applied at once; '' = none", '/{vehicle}/load_mass'),
    ParamSpec('mavlink.udp_outs', STRING_ARRAY, "per vehicle of vehicle_names, its 'host:port' "
              "ground-station UDP link (the SITL runner gives each vehicle's bridge one); [] = none", []),
    ParamSpec('vehicle.initial_positions', DOUBLE_ARRAY, 'initial positions, x y z per vehicle '
              'of vehicle_names (m, ENU); required with several vehicles', []),
    ParamSpec('realism.pushes', STRING_ARRAY, "impulses 't body ix iy iz' (sim s, body name, N s "
              "world ENU)", []),
)


def specs() -> tuple:
    """SPECS, the ardupilot.* initial values and the telemetry.*_hz rates."""
    ardupilot = tuple(ParamSpec(f'ardupilot.{k}', DOUBLE, f'initial value of the ArduPilot '
                                f'parameter {k}', float(default))
                      for k, (default, _mtype) in PARAM_SPECS.items())
    telemetry = tuple(ParamSpec(f'telemetry.{k}_hz', DOUBLE, f'initial rate of {k} (Hz; 0 = off '
                                'until requested)', float(default), 0.0, 500.0)
                      for k, default in DEFAULT_RATES_HZ.items())
    return SPECS + ardupilot + telemetry


def check(p: dict) -> dict:
    """The cross-parameter checks; ``p`` from collect(specs(), ...), returned completed."""
    if p['physics_rate_hz'] % p['autopilot_rate_hz']:
        raise ConfigError('autopilot_rate_hz', f"{p['autopilot_rate_hz']} does not divide "
                          f"physics_rate_hz {p['physics_rate_hz']}")
    for name in ('mocap.topic_format', 'ground_truth_topic_format'):
        if '{body}' not in p[name]:
            raise ConfigError(name, "must contain '{body}'")
    for name in ('torque_topic_format', 'joint_torque_topic_format', 'load_mass_topic_format'):
        if p[name] and '{vehicle}' not in p[name]:
            raise ConfigError(name, "must contain '{vehicle}' (or be '')")
    if not sum(x * x for x in p['manipulator.initial_direction']) > 1e-12:
        raise ConfigError('manipulator.initial_direction', f"{p['manipulator.initial_direction']} must be non-zero")
    if not p['vehicle_name'] or '/' in p['vehicle_name']:
        raise ConfigError('vehicle_name', f"{p['vehicle_name']!r} must be a non-empty name")
    names = list(p['vehicle_names']) or [p['vehicle_name']]
    if len(set(names)) != len(names) or any(not n or '/' in n for n in names):
        raise ConfigError('vehicle_names', f'{names} must be distinct non-empty names')
    per = VEHICLES_PER_KIND[p['system']]
    if len(names) % per:
        raise ConfigError('vehicle_names', f"system {p['system']} takes vehicles in groups of {per}, got {len(names)}")
    if len(names) > 1 and p['mavlink.udp_out']:
        raise ConfigError('mavlink.udp_out', 'one UDP ground-station link is for one vehicle; with '
                          'several, give mavlink.udp_outs (one per vehicle) or connect to their TCP ports')
    outs = list(p['mavlink.udp_outs'])
    if outs and (len(outs) != len(names) or p['mavlink.udp_out']):
        raise ConfigError('mavlink.udp_outs', f"{len(outs)} links for {len(names)} vehicles"
                          + (" (and mavlink.udp_out is set too)" if p['mavlink.udp_out'] else ''))
    p['mavlink.udp_outs'] = outs or [p['mavlink.udp_out']] + [''] * (len(names) - 1)
    pos = list(p['vehicle.initial_positions'])
    if len(names) == 1 and not pos:
        pos = list(p['vehicle.initial_position'])
    if len(pos) != 3 * len(names):
        raise ConfigError('vehicle.initial_positions', f'{len(pos)} numbers for {len(names)} vehicles '
                          f'(x y z each, m ENU)')
    p['vehicle_names'] = names
    p['vehicle.initial_positions'] = [pos[3 * i:3 * i + 3] for i in range(len(names))]
    att = list(p['vehicle.initial_attitudes']) or [0.0, 0.0, p['vehicle.initial_yaw']] * len(names)
    if len(att) != 3 * len(names):
        raise ConfigError('vehicle.initial_attitudes', f'{len(att)} numbers for {len(names)} vehicles '
                          f'(roll pitch yaw each, rad)')
    p['vehicle.initial_attitudes'] = [att[3 * i:3 * i + 3] for i in range(len(names))]
    try:
        p['mocap.occlusions'] = tuple(parse_occlusion(s) for s in p['mocap.occlusions'] if s.strip())
    except ValueError as e:
        raise ConfigError('mocap.occlusions', str(e)) from None
    try:
        p['realism.pushes'] = tuple(parse_push(s) for s in p['realism.pushes'] if s.strip())
    except ValueError as e:
        raise ConfigError('realism.pushes', str(e)) from None
    if min(p['realism.rotor_drag']) < 0.0:
        raise ConfigError('realism.rotor_drag', f"{p['realism.rotor_drag']} must be >= 0 on every axis")
    hover = p['vehicle.mass'] * 9.81 / p['vehicle.thrust_max']
    if hover >= 1.0:
        raise ConfigError('vehicle.thrust_max', f"{p['vehicle.thrust_max']} N cannot lift "
                          f"{p['vehicle.mass']} kg")
    return p
