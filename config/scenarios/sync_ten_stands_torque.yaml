# SITL: the torque laws of 3.4 on ten attitude stands with the graph of Fig 3.19 (two 5-cycles
# joined by the edge stand1-stand6). Each stand's sync_agent computes T_i of (3.4.34) from its
# neighbours' directions and its body rate and sends it to the plant's torque input
# (sil_plant torque_topic_format): ArduPilot has no torque interface, so no bridge is in this
# loop -- a lab would run such an experiment on its own stand controller. n_bar = the thrust
# axis; the distances of Fig 3.20, scaled for the IRIS inertia: f_1 = 2 gamma tan^2(arccos(1 - s)/2)
# on edge 1 (stand1-stand6), f_k = gamma s elsewhere (per edge: edge_distances); the torque bound
# k sigma_x + 3 gamma = 0.8 N m of the linear edges, inside the plant's 2 N m (edge 1's slope
# grows with its angle: tan_squared is unbounded towards antipodal directions). Started tilted up to 0.5 rad about random headings.
#   tps_sitl run config/scenarios/sync_ten_stands_torque.yaml
description: ten attitude stands, torque law (3.4.34) on Fig 3.19's graph, through the plant's torque input
vehicles:
  - {name: stand1, initial_position: [0.0, 0.0, 1.0], initial_rpy: [-0.264, -0.397, -0.624],
     nodes: {sync: {parameters: {neighbours: [stand2, stand5, stand6], edge_distances: [linear, linear, tan_squared],
                                  edge_distance_gammas: [0.2, 0.2, 0.4]}}}}
  - {name: stand2, initial_position: [1.5, 0.0, 1.0], initial_rpy: [-0.345, -0.433, -0.590],
     nodes: {sync: {parameters: {neighbours: [stand1, stand3]}}}}
  - {name: stand3, initial_position: [3.0, 0.0, 1.0], initial_rpy: [0.418, 0.300, 1.591],
     nodes: {sync: {parameters: {neighbours: [stand2, stand4]}}}}
  - {name: stand4, initial_position: [4.5, 0.0, 1.0], initial_rpy: [-0.278, 0.037, -1.340],
     nodes: {sync: {parameters: {neighbours: [stand3, stand5]}}}}
  - {name: stand5, initial_position: [6.0, 0.0, 1.0], initial_rpy: [-0.327, -0.394, -1.714],
     nodes: {sync: {parameters: {neighbours: [stand4, stand1]}}}}
  - {name: stand6, initial_position: [0.0, 1.5, 1.0], initial_rpy: [0.427, 0.329, 1.840],
     nodes: {sync: {parameters: {neighbours: [stand7, stand10, stand1], edge_distances: [linear, linear, tan_squared],
                                  edge_distance_gammas: [0.2, 0.2, 0.4]}}}}
  - {name: stand7, initial_position: [1.5, 1.5, 1.0], initial_rpy: [0.300, -0.307, -1.141],
     nodes: {sync: {parameters: {neighbours: [stand6, stand8]}}}}
  - {name: stand8, initial_position: [3.0, 1.5, 1.0], initial_rpy: [0.127, 0.232, 2.128],
     nodes: {sync: {parameters: {neighbours: [stand7, stand9]}}}}
  - {name: stand9, initial_position: [4.5, 1.5, 1.0], initial_rpy: [0.380, -0.413, 0.635],
     nodes: {sync: {parameters: {neighbours: [stand8, stand10]}}}}
  - {name: stand10, initial_position: [6.0, 1.5, 1.0], initial_rpy: [0.172, 0.006, -1.933],
     nodes: {sync: {parameters: {neighbours: [stand9, stand6]}}}}
real_time_factor: 1.0
lock_step: true
nodes:
  plant:
    executable: sil_plant
    params_file: config/sil_plant_quadrotor.yaml
    parameters:
      backend: model
      system: attitude_stand
      torque_topic_format: /{vehicle}/torque_command
      realism.rotor_drag: [0.0, 0.0, 0.0]
  mocap:
    executable: mocap_ingest
    params_file: config/mocap_ingest.yaml
    parameters:
      bodies: [stand1, stand2, stand3, stand4, stand5, stand6, stand7, stand8, stand9, stand10]
      output_namespaces: [stand1, stand2, stand3, stand4, stand5, stand6, stand7, stand8, stand9, stand10]
      body_offset:
        stand1: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        stand2: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        stand3: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        stand4: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        stand5: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        stand6: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        stand7: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        stand8: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        stand9: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        stand10: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
      stale_timeout_s: 0.3
  sync:
    executable: sync_agent
    params_file: config/sync_agent.yaml
    per_vehicle: true
    parameters:
      agent: '{vehicle}'
      law: torque_s2
      distance: linear
      distance_gamma: 0.2              # N m
      k_omega: 0.2
      sigma_x: 1.0                     # rad/s
      rate_max: 1.0                    # N m per axis (the torque clip)
mission:
  - {step: fly, duration_s: 30}
record:
  topics: ['/{vehicle}/odom', '/{vehicle}/sync/attitude', '/{vehicle}/torque_command']
report:
  settle_time_s: 0.0
pass_criteria:
  - mission.completed == true
  - synchronization.directions.initial_max_deg > 30
  - synchronization.directions.final_max_deg < 2
