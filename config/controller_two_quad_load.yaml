# tps_controller, system two_quad_load: two IRIS+ carrying a 1.1 kg load on two 1.2 m cables
# (thesis 2.7.6, Fig 2.26); the LOAD flies the circle (cos 0.5 t, sin 0.5 t, 1) with the cables
# 30 deg apart and equal shares. One controller for both vehicles: run it in vehicle 1's
# namespace; vehicle 2's odometry and setpoint topics are absolute.
#   tps_controller --ros-args --params-file config/controller_two_quad_load.yaml -r __ns:=/uav1
# '/**' applies to any node name and namespace. Units SI, frames world ENU / body FLU.
/**:
  ros__parameters:
    system: two_quad_load
    output_level: force            # the law's U_i: the world force each vehicle's thrust applies
    rate_hz: 200.0
    trigger: odometry              # on each complete mocap frame (both vehicles and the load)
    odom_topic: odom               # -> /uav1/odom
    vehicle2_odom_topic: /uav2/odom
    vehicle2_frame: uav2/base_link
    vehicle2_setpoint_topic: /uav2/setpoint/force
    load_odom_topic: /load/odom
    load_frame: load/base_link
    tracking_lost_topics: [tracking_lost, /uav2/tracking_lost, /load/tracking_lost]
    world_frame: world
    body_frame: ""                 # '' -> '<namespace>/base_link', e.g. uav1/base_link
    odom_timeout_s: 0.1
    max_future_s: 0.02
    quat_tolerance: 0.001
    jump_speed_mps: 10.0
    jump_margin_m: 0.05
    jump_rate_radps: 20.0
    jump_margin_rad: 0.1
    # IRIS+ (thesis 2.4.6 mass; RotorS iris inertia)
    mass: 1.442
    inertia: [0.0347563, 0.0458929, 0.0977]
    gravity: 9.81
    vehicle2_mass: 1.442
    load_mass: 1.1
    cable_length: 1.2
    cable2_length: 1.2
    load_share: 0.5                # w1 (w2 = 1 - w1): T1/T2 = w1/w2
    cable_angle_deg: 30.0          # theta_star
    rotation_rate: 0.0             # omega_psi_star (rad/s)
    angle_k_omega: 6.0             # (2.7.54), 2.7.6
    angle_k_theta: 4.0
    rotation_k_omega: 1.0          # (2.7.55)
    singular_margin: 0.05
    cable_tolerance_m: 0.05
    # the load's TPS: Section 2.4.6's gains and Example 2.2.1's double-integrator law (the
    # thesis flies [66]'s law, gains not given)
    di_u_inf: 1.3797999199359359
    di_k: 1.0
    v_theta: 50.0
    k_theta: 1.0
    v_omega: 50.0
    k_omega: 1.0
    eps: 0.0                       # 0: linear V_theta
    alpha: 1.0
    k_yaw: 2.0                     # unused by this law (yaw left to the autopilots)
    k_yaw_rate: 10.0
    # limits
    max_tilt_rad: 0.6109           # 35 deg
    thrust_min: 1.0                # N
    thrust_max: 30.0               # N (IRIS+ about 2.1 x hover)
    geofence_min: [-3.0, -3.0, -0.1]
    geofence_max: [3.0, 3.0, 3.5]
    land_speed_mps: 0.3
    land_z: 0.0
    land_tolerance_m: 0.05
    trajectory:
      type: circle
      center: [0.0, 0.0, 1.0]
      radius: 1.0
      period: 12.566370614359172   # 4 pi: 0.5 rad/s
      phase: 0.0
      ramp_time: 0.0
      yaw: 0.0
      yaw_rate: 0.0
