# SITL: the quadrotor circle of quadrotor_circle_force.yaml at the THRUST + BODY RATES level:
# the controller's rate-level output (2.3.12)-(2.3.14) goes as SET_ATTITUDE_TARGET with body
# rates and thrust (type mask 128); the emulated ArduCopter closes the rate loop.
#   tps_sitl run config/scenarios/quadrotor_circle_thrust_rates.yaml
base: quadrotor_circle_force.yaml
description: quadrotor circle, thrust + body rates
nodes:
  controller:
    parameters:
      output_level: thrust_rates
  bridge:
    parameters:
      setpoint_path: rates
record:
  topics: [/uav1/odom, /uav1/setpoint/thrust_rates, /uav1/controller/state, /uav1/controller/status,
           /uav1/controller/abort, /uav1/tracking_lost, /uav1/mavlink/failsafe, /uav1/mavlink/mode,
           /uav1/mavlink/armed]
# body rates skip the attitude loop: the in-process rate-level figure (3.8 mm) plus the
# transport and mocap delay (~15 ms at 0.63 m/s); measured 8.2 mm RMS
pass_criteria:
  - mission.completed == true
  - vehicles./uav1.tracking_error.rms_m < 0.02
  - vehicles./uav1.tracking_error.max_m < 0.05
  - vehicles./uav1.setpoints.rate_hz > 150
