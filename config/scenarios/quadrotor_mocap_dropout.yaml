# SITL fault injection: the quadrotor circle (force level) loses its mocap body for 1 s
# mid-flight (sil_plant occlusion of uav1, sim time). mocap_ingest declares tracking lost
# after stale_timeout_s, the controller withholds its setpoints, and the bridge's failsafe
# ladder commands LAND; the vehicle lands and disarms. Fault times are sim seconds on the
# plant's clock (it starts at initial_time_s = 1 s); the trajectory starts at a fixed sim
# time so the fault falls 10 s into the circle.
#   tps_sitl run config/scenarios/quadrotor_mocap_dropout.yaml
base: quadrotor_circle_force.yaml
description: quadrotor circle with a 1 s mocap dropout -> failsafe LAND
mission:
  - {step: wait_heartbeat, timeout_s: 60}
  - {step: wait_external_nav, timeout_s: 30}
  - {step: arm, timeout_s: 20}
  - {step: takeoff, z: 1.0, timeout_s: 30}
  - {step: start_trajectory, not_before_s: 20.0}
  - {step: fly, duration_s: 20, expect_failsafe: true}
  - {step: disarm, timeout_s: 40, auto_disarm_s: 30}
faults:
  - {type: mocap_dropout, body: uav1, start_s: 30.0, duration_s: 1.0}
record:
  topics: [/clock, /uav1/odom, /mocap/uav1/pose, /uav1/setpoint/force, /uav1/controller/state,
           /uav1/controller/status, /uav1/controller/abort, /uav1/tracking_lost,
           /uav1/mavlink/failsafe, /uav1/mavlink/mode, /uav1/mavlink/armed, /uav1/ground_truth]
report:
  settle_time_s: 5.0
pass_criteria:
  - mission.completed == true
  - mission.failsafe_land == true
  - mission.disarmed == true
  - mission.final_altitude_m < 0.1
  - event ~ -> LAND (mocap
