# SITL: thesis 2.5.7 hover experiment (Fig 2.15): the load hovers at (0, 0, 0.5) under the
# saturated law and is pushed in x, then y, then the vehicle in x (realism.pushes, sim time:
# 8, 18 and 28 s after the trajectory starts at sim t = 20 s; 0.05 N s on the load, 0.3 N s
# on the vehicle as in tps_sim_bridge.figures.load_experiments).
#   tps_sitl run config/scenarios/load_hover_pushes.yaml
base: load_circle.yaml
description: 2.5.7 hover with pushes, saturated law
nodes:
  plant:
    parameters:
      realism.pushes: ["28.0 load 0.05 0.0 0.0", "38.0 load 0.0 0.05 0.0", "48.0 uav1 0.3 0.0 0.0"]
  controller:
    parameters:
      trajectory:
        type: hover
        position: [0.0, 0.0, 0.5]
        center: null
        radius: null
        period: null
        phase: null
        ramp_time: null
mission:
  - {step: wait_heartbeat, timeout_s: 60}
  - {step: wait_external_nav, timeout_s: 30}
  - {step: arm, timeout_s: 20}
  - {step: takeoff, z: 1.4, timeout_s: 30}
  - {step: start_trajectory, not_before_s: 20.0}
  - {step: fly, duration_s: 40}
  - {step: land, z: 0.9, timeout_s: 40}   # the vehicle is L above the landed load
  - {step: disarm, timeout_s: 40}
report:
  settle_time_s: 5.0
pass_criteria:
  - mission.completed == true
  - vehicles./uav1.tracking_error.max_m < 0.3
  - vehicles./uav1.cable_angles.max_total_deg < 15.0
