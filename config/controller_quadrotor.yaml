# tps_controller, system quadrotor: an IRIS+ flying the thesis circle (1 m radius, 10 s
# period, 1 m altitude) through the TPS law with the gains of Section 2.4.6.
#   tps_controller --ros-args --params-file config/controller_quadrotor.yaml -r __ns:=/uav1
# '/**' applies to any node name and namespace. Units SI, frames world ENU / body FLU.
/**:
  ros__parameters:
    system: quadrotor
    output_level: thrust_rates     # force | thrust_rates | torque
    rate_hz: 200.0
    trigger: odometry              # odometry (on each complete mocap frame) | timer (rate_hz only)
    odom_topic: odom               # -> /uav1/odom
    tracking_lost_topics: [tracking_lost]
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
    # rotor drag per unit mass (1/s, body axes): IRIS-like (RotorS iris: 0.14 /s horizontal;
    # climb term estimated); fit your vehicle's from a flight bag with
    # `python -m tps_sim_bridge.bags.drag_fit BAG --mass 1.442`. [0, 0, 0]
    # flies the law of (2.3.20) without drag.
    rotor_drag: [0.14, 0.14, 0.05]
    # constant-force estimator (wind, mass and thrust-model errors): force / thrust_rates only
    use_force_estimator: true
    force_estimator_k_b: 4.0
    force_estimator_b_max: 0.0     # N; 0 = 30 % of the weight (4.2 N here)
    # TPS gains (Section 2.4.6) and the double-integrator law of Example 2.2.1
    di_u_inf: 1.3797999199359359
    di_k: 1.0
    v_theta: 50.0
    k_theta: 1.0
    v_omega: 50.0
    k_omega: 1.0
    eps: 0.0                       # 0: linear V_theta
    alpha: 1.0
    k_yaw: 2.0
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
