# tps_controller, system slung_load: an IRIS+ carrying a 0.144 kg load on a 0.5 m cable
# (thesis 2.4.6); the LOAD flies the circle (1 m radius, 0.1 rev/s, 1 m altitude) with the
# thrust-disturbance estimator (k_b = 5, eps = 0.3).
#   tps_controller --ros-args --params-file config/controller_slung_load.yaml -r __ns:=/uav1
# '/**' applies to any node name and namespace. Units SI, frames world ENU / body FLU.
/**:
  ros__parameters:
    system: slung_load
    output_level: force            # the load law outputs the world force on the vehicle
    rate_hz: 200.0
    trigger: odometry              # odometry (on each complete mocap frame) | timer (rate_hz only)
    odom_topic: odom               # -> /uav1/odom
    load_odom_topic: /load/odom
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
    # IRIS+ (thesis 2.4.6 mass; RotorS iris inertia)
    mass: 1.442
    inertia: [0.0347563, 0.0458929, 0.0977]
    gravity: 9.81
    load_mass: 0.144
    cable_length: 0.5
    cable_tolerance_m: 0.05
    use_estimator: true
    estimator_k_b: 5.0
    estimator_eps: 0.3
    estimator_b_max: 0.5
    # 'full' is (2.4.26) as printed; with real mocap noise on the cable rate its omega block
    # biases b_hat (-0.45 N against +0.2 N in SIL, the load climbs). 'translational' keeps
    # Phi's velocity block only: docs/thesis.md (readings), tps_control/disturbance.py
    estimator_regressor: translational
    # TPS gains (Section 2.4.6) and the double-integrator law of Example 2.2.1
    di_u_inf: 1.3797999199359359
    di_k: 1.0
    v_theta: 50.0
    k_theta: 1.0
    v_omega: 50.0
    k_omega: 1.0
    eps: 0.0                       # 0: linear V_theta
    alpha: 1.0
    k_yaw: 2.0                     # unused by the load law (yaw left to the autopilot)
    k_yaw_rate: 10.0
    # limits
    max_tilt_rad: 0.6109           # 35 deg
    thrust_min: 1.0                # N
    thrust_max: 30.0               # N (IRIS+ about 2.1 x hover)
    geofence_min: [-2.5, -2.5, -0.1]
    geofence_max: [2.5, 2.5, 2.5]
    land_speed_mps: 0.3
    land_z: 0.0
    land_tolerance_m: 0.05
    trajectory:
      type: circle
      center: [0.0, 0.0, 1.0]
      radius: 1.0
      period: 10.0
      phase: 0.0
      ramp_time: 0.0
      yaw: 0.0
      yaw_rate: 0.0
