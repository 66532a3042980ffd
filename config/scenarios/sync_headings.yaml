# SITL: three hovering quadrotors synchronize their headings (sync_agent law heading: (3.3.16)
# about the vertical, from relative headings only). Each flies tps_controller's hover at its
# own point; the yaw -- the free input of 2.3 -- comes from its sync_agent on yaw_reference.
# They start 126 deg apart (yaws 0, 1.2, -1.0 rad) on a complete graph.
#   tps_sitl run config/scenarios/sync_headings.yaml
description: three hovering quadrotors align their headings (sync_agent heading -> tps_controller yaw)
vehicles:
  - {name: uav1, initial_position: [-1.5, 0.0, 0.0], initial_rpy: [0.0, 0.0, 0.0],
     nodes: {controller: {parameters: {trajectory.position: [-1.5, 0.0, 1.0]}},
             sync: {parameters: {neighbours: [uav2, uav3]}}}}
  - {name: uav2, initial_position: [0.0, 0.0, 0.0], initial_rpy: [0.0, 0.0, 1.2],
     nodes: {controller: {parameters: {trajectory.position: [0.0, 0.0, 1.0]}},
             sync: {parameters: {neighbours: [uav1, uav3]}}}}
  - {name: uav3, initial_position: [1.5, 0.0, 0.0], initial_rpy: [0.0, 0.0, -1.0],
     nodes: {controller: {parameters: {trajectory.position: [1.5, 0.0, 1.0]}},
             sync: {parameters: {neighbours: [uav1, uav2]}}}}
real_time_factor: 1.0
lock_step: true
nodes:
  plant:
    executable: sil_plant
    params_file: config/sil_plant_quadrotor.yaml
    parameters:
      backend: model
      system: quadrotor
      ardupilot.GUID_OPTIONS: 8.0
      ardupilot.ATC_ANGLE_BOOST: 0.0
  mocap:
    executable: mocap_ingest
    params_file: config/mocap_ingest.yaml
    parameters:
      bodies: [uav1, uav2, uav3]
      output_namespaces: [uav1, uav2, uav3]
      body_offset:
        uav2: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        uav3: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
      stale_timeout_s: 0.3
  sync:
    executable: sync_agent
    params_file: config/sync_agent.yaml
    per_vehicle: true
    parameters:
      agent: '{vehicle}'
      law: heading
      gain: 0.3                        # 1/s
      rate_max: 0.5                    # rad/s
  controller:
    executable: tps_controller
    params_file: config/controller_quadrotor.yaml
    per_vehicle: true
    parameters:
      output_level: thrust_rates
      odom_timeout_s: 0.3
      max_future_s: 0.1
      yaw_reference_topic: yaw_reference     # the sync agent's
      trajectory:
        type: hover
        center: null
        radius: null
        period: null
        phase: null
        ramp_time: null
  bridge:
    executable: mavlink_bridge
    params_file: config/mavlink_bridge.yaml
    per_vehicle: true
    parameters:
      setpoint_path: rates
      extnav.message: both
      thrust.max_thrust_n: 28.29
      poll_rate_hz: 100.0
      failsafe.mocap_timeout_s: 1.0
      failsafe.link_timeout_s: 5.0
      setpoint_max_age_s: 0.3
mission:
  - {step: wait_heartbeat, timeout_s: 60}
  - {step: wait_external_nav, timeout_s: 30}
  - {step: arm, timeout_s: 20}
  - {step: takeoff, z: 1.0, timeout_s: 30}     # ends in the controller's HOLD: the headings turn
  - {step: fly, duration_s: 25}
  - {step: land, timeout_s: 40}
  - {step: disarm, timeout_s: 40}
record:
  topics: ['/{vehicle}/odom', '/{vehicle}/sync/attitude', '/{vehicle}/yaw_reference',
           '/{vehicle}/setpoint/thrust_rates', '/{vehicle}/controller/state', '/{vehicle}/controller/status',
           '/{vehicle}/mavlink/failsafe', '/{vehicle}/mavlink/mode', '/{vehicle}/mavlink/armed']
report:
  settle_time_s: 0.0
pass_criteria:
  - mission.completed == true
  - synchronization.final_max_angle_rad < 0.035   # 2 deg, landed: the headings agree
