# SITL: Chapter 3's kinematic synchronization on a lab's attitude test stands. Six quadrotors on
# ball joints (sil_plant system attitude_stand: they turn about their centres of mass, never
# translate), each behind its own emulated ArduCopter and mavlink_bridge; one sync_agent per
# stand (kinematic S2 law (3.3.30), n_bar = the thrust axis) on a cycle graph, each hearing only
# its two neighbours' sync messages. The body rates go through ArduCopter's rate loop
# (SET_ATTITUDE_TARGET with rates). Started tilted up to 35 deg (58 deg between the farthest
# two); stand4's mocap goes dark for 5 s mid-run: it falls silent, its neighbours drop it, the
# path of the other five stays connected and keeps synchronizing; it rejoins when its mocap
# returns (levelled by its bridge's LAND failsafe, it is then a still agent the rest align to).
#   tps_sitl run config/scenarios/sync_six_stands.yaml
description: six attitude stands synchronize their thrust axes (kinematic S2, cycle graph)
vehicles:
  - {name: stand1, initial_position: [-1.5, -0.75, 1.0], initial_rpy: [0.5, 0.0, 0.0],
     nodes: {sync: {parameters: {neighbours: [stand6, stand2]}}}}
  - {name: stand2, initial_position: [0.0, -0.75, 1.0], initial_rpy: [0.0, 0.5, 0.3],
     nodes: {sync: {parameters: {neighbours: [stand1, stand3]}}}}
  - {name: stand3, initial_position: [1.5, -0.75, 1.0], initial_rpy: [-0.4, 0.25, -0.5],
     nodes: {sync: {parameters: {neighbours: [stand2, stand4]}}}}
  - {name: stand4, initial_position: [-1.5, 0.75, 1.0], initial_rpy: [0.2, -0.5, 1.0],
     nodes: {sync: {parameters: {neighbours: [stand3, stand5]}}}}
  - {name: stand5, initial_position: [0.0, 0.75, 1.0], initial_rpy: [-0.35, -0.35, 2.0],
     nodes: {sync: {parameters: {neighbours: [stand4, stand6]}}}}
  - {name: stand6, initial_position: [1.5, 0.75, 1.0], initial_rpy: [0.4, 0.4, -1.5],
     nodes: {sync: {parameters: {neighbours: [stand5, stand1]}}}}
real_time_factor: 1.0
lock_step: true
nodes:
  plant:
    executable: sil_plant
    params_file: config/sil_plant_quadrotor.yaml
    parameters:
      backend: model
      system: attitude_stand
      ardupilot.GUID_OPTIONS: 8.0      # SET_ATTITUDE_TARGET thrust is thrust: > 0 leaves the landed state
      ardupilot.ATC_ANGLE_BOOST: 0.0   # the bridge's preflight: the thrust is not divided by cos(tilt)
      realism.rotor_drag: [0.0, 0.0, 0.0]   # a stand does not move through the air
  mocap:
    executable: mocap_ingest
    params_file: config/mocap_ingest.yaml
    parameters:
      bodies: [stand1, stand2, stand3, stand4, stand5, stand6]
      output_namespaces: [stand1, stand2, stand3, stand4, stand5, stand6]
      body_offset:
        stand1: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        stand2: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        stand3: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        stand4: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        stand5: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        stand6: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
      stale_timeout_s: 0.3
  sync:
    executable: sync_agent
    params_file: config/sync_agent.yaml
    per_vehicle: true
    parameters:
      agent: '{vehicle}'
      law: kinematic_s2
      gain: 0.5                        # 1/s: the cycle's slowest mode decays in ~2 s; the
      rate_max: 1.0                    # silence below falls mid-convergence
  bridge:
    executable: mavlink_bridge
    params_file: config/mavlink_bridge.yaml
    per_vehicle: true
    parameters:
      setpoint_path: rates
      extnav.message: both
      thrust.max_thrust_n: 28.29       # = the plant's vehicle.thrust_max
      poll_rate_hz: 100.0
      failsafe.mocap_timeout_s: 10.0   # a stand cannot fall: the dropout below must not land it
      failsafe.link_timeout_s: 5.0
      setpoint_max_age_s: 0.3
faults:
  - {type: mocap_dropout, body: stand4, start_s: 6.0, duration_s: 5.0}
mission:
  - {step: wait_heartbeat, timeout_s: 60}
  - {step: wait_external_nav, timeout_s: 30}
  - {step: arm, idle_controller: false, timeout_s: 20}
  # stand4's mocap goes dark: its bridge's failsafe ladder commands LAND (tracking lost), which
  # on a stand levels it; it rejoins the graph when its mocap returns, as a still agent
  - {step: fly, duration_s: 35, expect_failsafe: true, vehicle: stand4}
  - {step: fly, duration_s: 35, vehicle: stand1}
  - {step: fly, duration_s: 35, vehicle: stand2}
  - {step: fly, duration_s: 35, vehicle: stand3}
  - {step: fly, duration_s: 35, vehicle: stand5}
  - {step: fly, duration_s: 35, vehicle: stand6}
record:
  topics: ['/{vehicle}/odom', '/{vehicle}/sync/attitude', '/{vehicle}/setpoint/thrust_rates',
           '/{vehicle}/mavlink/failsafe', '/{vehicle}/mavlink/mode', '/{vehicle}/mavlink/armed']
report:
  settle_time_s: 0.0
pass_criteria:
  - mission.completed == true
  - synchronization.directions.initial_max_deg > 40
  - synchronization.directions.final_max_deg < 2
