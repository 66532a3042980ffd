# SITL: sync_six_stands.yaml with the complete synchronization law on SO(3) ((3.3.16): h_ij =
# R_i^T R_j): the whole attitudes align, yaw included (the S2 law leaves the yaw free).
#   tps_sitl run config/scenarios/sync_six_stands_so3.yaml
base: sync_six_stands.yaml
description: six attitude stands synchronize their whole attitudes (kinematic SO(3), cycle graph)
nodes:
  sync:
    parameters:
      law: kinematic_so3
pass_criteria:
  - mission.completed == true
  - synchronization.directions.initial_max_deg > 40
  - synchronization.directions.final_max_deg < 2
  - synchronization.final_max_angle_rad < 0.035      # 2 deg: the full relative rotations too
