# SITL: thesis 2.5.7 square experiment (Fig 2.16): the load visits the corners
# (+-1.2, +-1.2, 0.5) in rest-to-rest moves of 10 s each under the saturated law.
#   tps_sitl run config/scenarios/load_square.yaml
base: load_circle.yaml
description: 2.5.7 square, saturated law
nodes:
  controller:
    parameters:
      trajectory:
        type: waypoints
        points: [0.0, 0.0, 0.5, 1.2, 1.2, 0.5, 1.2, -1.2, 0.5, -1.2, -1.2, 0.5, -1.2, 1.2, 0.5, 0.0, 0.0, 0.5]
        durations: [10.0]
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
  - {step: start_trajectory}
  - {step: fly, duration_s: 55}
  - {step: land, z: 0.9, timeout_s: 40}   # the vehicle is L above the landed load
  - {step: disarm, timeout_s: 40}
report:
  settle_time_s: 5.0
pass_criteria:
  - mission.completed == true
  - vehicles./uav1.tracking_error.rms_m < 0.2
  - vehicles./uav1.cable_angles.std_max_deg < 5.0
