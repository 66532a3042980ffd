# sync_agent: one agent of a synchronizing group (thesis 3.3.30 / 3.3.16).
#   sync_agent --ros-args --params-file config/sync_agent.yaml -r __ns:=/stand1 -p agent:=stand1 \
#              -p "neighbours:=[stand2, stand6]"
# Run one per agent, in the agent's namespace, beside its mavlink_bridge (setpoint_path: rates).
# '/**' applies to any node name and namespace. Units SI, angles rad, body frame FLU. The
# per-edge and schedule arrays are commented out: an empty list has no ROS type (give them with -p).
/**:
  ros__parameters:
    agent: stand1                      # set per agent (-p agent:=...)
    neighbours: [stand2, stand6]       # its row of the graph (a cycle of six here)
    law: kinematic_s2                  # kinematic_s2 (3.3.30) | kinematic_so3 (3.3.16)
    n_bar: [0.0, 0.0, 1.0]             # the thrust axes are synchronized
    weight: constant                   # w(theta) = gain
    gain: 1.0                          # 1/s
    # edge_weights: []                 # per edge (aligned with neighbours); [] = weight on every edge
    # edge_gains: []                   # per edge (1/s); [] = gain on every edge
    # schedule_times: []               # time schedule of the neighbour set (s); [] = static list
    # schedule_neighbours: []          # per entry: comma-separated names allowed from its start
    schedule_period_s: 0.0             # the schedule repeats (s); 0 = once
    schedule_start_s: 0.0              # clock time (s) of schedule time 0
    command_rate_hz: 0.0               # 0 = a command per own odometry sample (lock-step needs 0)
    rate_max: 1.0                      # rad/s per axis
    thrust_n: 14.15                    # a stand carries the weight: any; the IRIS hover thrust
    timeout_s: 0.2
    dwell_s: 0.5
    max_future_s: 0.05
    heading_lead_s: 0.5                # law heading: psi_star = psi + lead * rate
    distance: linear                   # torque laws (3.4.34): f = gamma s on every edge
    distance_gamma: 1.0
    # edge_distances: []               # per edge; [] = distance on every edge
    # edge_distance_gammas: []         # per edge (N m); [] = distance_gamma on every edge
    k_omega: 1.0
    sigma_x: 1.0
    inertia: [0.0347563, 0.0458929, 0.0977]   # IRIS principal moments (torque_s2_constrained)
    unit_tol: 0.001
    odom_topic: odom
    neighbour_topic_format: /{agent}/sync/attitude
    world_frame_id: world
    body_frame: ''
    diagnostics_period_s: 1.0
