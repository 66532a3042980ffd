# tps_controller, system manipulator: an IRIS+ with a rigid manipulator on a ball joint at its
# centre of mass (thesis 2.6.6: M = 1.442 kg, end mass m = 0.35 kg, L = 0.35 m). The quadrotor
# flies the circle (1 m radius, 0.2 rev/s, 1 m altitude) while the manipulator swings as in
# Fig 2.19, n_star = (0, sin gamma, cos gamma), gamma = pi/4 cos(pi t / 5); thrust + body rates
# to the autopilot, the manipulator's torque to the plant (joint_torque), the thrust-disturbance
# estimator of (2.6.26)-(2.6.31) with the gains of 2.6.6.
#   tps_controller --ros-args --params-file config/controller_manipulator.yaml -r __ns:=/uav1
# '/**' applies to any node name and namespace. Units SI, frames world ENU / body FLU.
/**:
  ros__parameters:
    system: manipulator
    output_level: thrust_rates     # the law's outputs: thrust and the quadrotor's angular velocity
    rate_hz: 200.0
    trigger: odometry              # odometry (on each complete mocap frame) | timer (rate_hz only)
    odom_topic: odom               # -> /uav1/odom
    load_odom_topic: /load/odom    # the end mass
    load_frame: load/base_link
    tracking_lost_topics: [tracking_lost, /load/tracking_lost]
    world_frame: world
    body_frame: ""                 # '' -> '<namespace>/base_link', e.g. uav1/base_link
    odom_timeout_s: 0.1
    max_future_s: 0.02
    quat_tolerance: 0.001
    jump_speed_mps: 10.0
    jump_margin_m: 0.05
    jump_rate_radps: 20.0
    jump_margin_rad: 0.1
    # IRIS+ (thesis 2.6.6 masses; RotorS iris inertia) and the manipulator
    mass: 1.442
    inertia: [0.0347563, 0.0458929, 0.0977]
    gravity: 9.81
    load_mass: 0.35
    manipulator_length: 0.35
    length_tolerance_m: 0.05
    joint_torque_topic: joint_torque   # -> /uav1/joint_torque: the plant's joint input
    load_mass_topic: load_mass         # -> /uav1/load_mass: a grasp / release (the plant takes it too)
    # the manipulator's direction reference n_star (end mass -> quadrotor) while TRACKING
    orientation:
      type: swing                  # fixed | swing
      direction: [0.0, 0.0, 1.0]   # fixed: hanging straight down
      amplitude: 0.7853981633974483  # swing: pi/4
      period: 10.0                 # swing: gamma = pi/4 cos(pi t / 5)
    hold_direction: [0.0, 0.0, 1.0]  # n_star in HOLD and LANDING
    # estimator (2.6.26)-(2.6.31), 2.6.6
    use_estimator: true
    estimator_k_b1: 1.0
    estimator_k_b2: 0.05
    estimator_eps: 0.1
    estimator_b_max: 0.3
    # x1 (centre of mass) TPS gains and the double-integrator law of Example 2.2.1 (2.6.6)
    di_u_inf: 1.3797999199359359
    di_k: 1.0
    v_theta: 50.0
    k_theta: 1.0
    v_omega: 50.0                  # unused: x1 flies at rate level
    k_omega: 1.0
    eps: 0.0                       # 0: linear V_theta
    alpha: 1.0
    # x2 (orientation) TPS gains (2.6.6)
    orientation_v_theta: 20.0
    orientation_k_theta: 1.0
    orientation_v_omega: 20.0
    orientation_k_omega: 1.0
    k_yaw: 2.0
    k_yaw_rate: 10.0               # unused (rate level)
    # limits
    max_tilt_rad: 0.6109           # 35 deg (flagged only at thrust_rates)
    thrust_min: 1.0                # N
    thrust_max: 30.0               # N
    geofence_min: [-2.5, -2.5, -0.5]   # the end mass hangs 0.35 m below the landed vehicle's centre
    geofence_max: [2.5, 2.5, 2.5]
    land_speed_mps: 0.3
    land_z: 0.0
    land_tolerance_m: 0.05
    trajectory:
      type: circle
      center: [0.0, 0.0, 1.0]
      radius: 1.0
      period: 5.0
      phase: 0.0
      ramp_time: 0.0
      yaw: 0.0
      yaw_rate: 0.0
