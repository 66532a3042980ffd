# sil_plant: IRIS+-like quadrotor (thesis mass, RotorS inertia) on the thesis model backend,
# ArduCopter emulation set up as in a mocap arena (external nav as the EKF source), 200 Hz
# mocap with a few ms latency and sub-mm noise.
/**:
  ros__parameters:
    backend: model
    system: quadrotor
    vehicle_name: uav1
    physics_rate_hz: 1200
    autopilot_rate_hz: 400
    real_time_factor: 1.0
    clock_rate_hz: 100.0             # /clock reaches every node (~40 us each in rclpy's TimeSource): 10 ms steps suffice
    initial_time_s: 1.0
    seed: 0
    world_frame_id: world
    vehicle.mass: 1.442
    vehicle.inertia: [0.0347563, 0.0458929, 0.0977]
    vehicle.thrust_max: 28.29          # 2 m g: hover at throttle 0.5
    vehicle.torque_max: [2.0, 2.0, 0.5]
    vehicle.thrust_expo: 0.65
    vehicle.initial_position: [0.0, 0.0, 0.0]
    vehicle.initial_yaw: 0.0
    realism.rotor_drag: [0.14, 0.14, 0.05]   # IRIS-like rotor drag (1/s at hover; plant/aero.py)
    inner.attitude_model: pid
    inner.ang_p: [4.5, 4.5, 4.5]
    inner.rate_p: [25.0, 25.0, 10.0]
    inner.rate_i: [10.0, 10.0, 2.0]
    inner.rate_d: [0.0, 0.0, 0.0]
    inner.rate_imax: 20.0
    inner.rate_max: [6.0, 6.0, 3.0]
    inner.k_theta_bar: 5.0
    mavlink.tcp_host: 127.0.0.1
    mavlink.tcp_port: 5760
    mavlink.udp_out: ""
    mavlink.sysid: 1
    mavlink.compid: 1
    mavlink.require_external_nav: true
    mavlink.ext_nav_timeout_s: 0.3
    ardupilot.GUID_OPTIONS: 0.0
    ardupilot.GUID_TIMEOUT: 3.0
    ardupilot.ATC_ANGLE_BOOST: 1.0
    ardupilot.MOT_THST_HOVER: 0.5      # = m g / thrust_max
    ardupilot.MOT_THST_EXPO: 0.65
    ardupilot.EK3_SRC1_POSXY: 6.0      # ExternalNav
    ardupilot.EK3_SRC1_VELXY: 6.0
    ardupilot.EK3_SRC1_POSZ: 6.0
    ardupilot.EK3_SRC1_VELZ: 6.0
    ardupilot.EK3_SRC1_YAW: 6.0
    telemetry.HEARTBEAT_hz: 1.0
    telemetry.SYS_STATUS_hz: 2.0
    telemetry.ATTITUDE_hz: 10.0
    telemetry.ATTITUDE_QUATERNION_hz: 0.0
    telemetry.LOCAL_POSITION_NED_hz: 10.0
    telemetry.BATTERY_STATUS_hz: 1.0
    mocap.rate_hz: 200.0
    mocap.latency_s: 0.005
    mocap.jitter_s: 0.0005
    mocap.position_noise_m: 0.0005
    mocap.attitude_noise_rad: 0.002
    mocap.dropout_prob: 0.0
    mocap.occlusions: [""]
    mocap.topic_format: /mocap/{body}/pose
    ground_truth_topic_format: /{body}/ground_truth
    battery.voltage_v: 16.0
    battery.capacity_mah: 5000.0
    battery.hover_current_a: 15.0
