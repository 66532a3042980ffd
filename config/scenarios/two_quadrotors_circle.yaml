# SITL: two quadrotors in one sil_plant world, each behind its own emulated ArduCopter (its own
# MAVLink link and system id) and its own tps_controller and mavlink_bridge, one mocap_ingest for
# both bodies. Both fly quadrotor_circle_thrust_rates.yaml's circle (1 m radius, 10 s period,
# 1 m up) half a period apart: uav2 is always on the far side of the centre, 2 m from uav1.
#   tps_sitl run config/scenarios/two_quadrotors_circle.yaml
description: two quadrotors, one circle, half a period apart (thrust + body rates)
vehicles:
  - name: uav1
    initial_position: [1.0, 0.0, 0.0]      # the circle's start at phase 0
  - name: uav2
    initial_position: [-1.0, 0.0, 0.0]     # ... at phase pi
    nodes:
      controller:
        parameters:
          trajectory.phase: 3.141592653589793
real_time_factor: 1.0
lock_step: true
nodes:
  plant:
    executable: sil_plant
    params_file: config/sil_plant_quadrotor.yaml
    parameters:
      backend: model
      system: quadrotor
      ardupilot.GUID_OPTIONS: 8.0      # bit 3: SET_ATTITUDE_TARGET thrust is thrust
      ardupilot.ATC_ANGLE_BOOST: 0.0   # the controller's thrust is already the full force
  mocap:
    executable: mocap_ingest
    params_file: config/mocap_ingest.yaml
    parameters:
      bodies: [uav1, uav2]
      output_namespaces: [uav1, uav2]
      body_offset:
        uav2: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
      stale_timeout_s: 0.3             # as quadrotor_circle_force.yaml
  controller:
    executable: tps_controller
    params_file: config/controller_quadrotor.yaml
    per_vehicle: true                  # controller_uav1 in /uav1, controller_uav2 in /uav2
    parameters:
      output_level: thrust_rates
      odom_timeout_s: 0.3
      max_future_s: 0.1
  bridge:
    executable: mavlink_bridge
    params_file: config/mavlink_bridge.yaml
    per_vehicle: true
    parameters:
      setpoint_path: rates
      extnav.message: both
      thrust.max_thrust_n: 28.29       # = the plant's vehicle.thrust_max
      poll_rate_hz: 100.0
      failsafe.mocap_timeout_s: 1.0
      failsafe.link_timeout_s: 5.0
      setpoint_max_age_s: 0.3
mission:                               # every vehicle's; start_trajectory at one sim time
  - {step: wait_heartbeat, timeout_s: 60}
  - {step: wait_external_nav, timeout_s: 30}
  - {step: arm, timeout_s: 20}
  - {step: takeoff, z: 1.0, timeout_s: 30}
  - {step: start_trajectory, not_before_s: 25.0, timeout_s: 60}
  - {step: fly, duration_s: 40}
  - {step: land, timeout_s: 40}
  - {step: disarm, timeout_s: 40}
record:
  topics: ['/{vehicle}/odom', '/{vehicle}/setpoint/thrust_rates', '/{vehicle}/controller/state',
           '/{vehicle}/controller/status', '/{vehicle}/controller/abort', '/{vehicle}/tracking_lost',
           '/{vehicle}/mavlink/failsafe', '/{vehicle}/mavlink/mode', '/{vehicle}/mavlink/armed']
report:
  settle_time_s: 30.0
# each vehicle as quadrotor_circle_thrust_rates.yaml (8.2 mm RMS alone); they share the plant
# and the mocap node, so a vehicle's figure must not change with the other one in the world
pass_criteria:
  - mission.completed == true
  - vehicles./uav1.tracking_error.rms_m < 0.02
  - vehicles./uav2.tracking_error.rms_m < 0.02
  - vehicles./uav1.tracking_error.max_m < 0.05
  - vehicles./uav2.tracking_error.max_m < 0.05
  - vehicles./uav1.setpoints.rate_hz > 150
  - vehicles./uav2.setpoints.rate_hz > 150
  # 2 m apart on the circle; the least, 1.80 m, comes as the circle starts at full speed from the
  # hover (each vehicle cuts ~0.1 m inside it); an IRIS+ spans 0.55 m
  - group.min_separation_m > 1.5
