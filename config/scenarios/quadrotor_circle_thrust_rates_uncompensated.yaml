# SITL: quadrotor_circle_thrust_rates.yaml with the controller blind to the plant's IRIS-like
# rotor drag (no drag model, no force estimator): the figure the compensation is measured
# against (README's results table).
#   tps_sitl run config/scenarios/quadrotor_circle_thrust_rates_uncompensated.yaml
base: quadrotor_circle_thrust_rates.yaml
description: quadrotor circle, thrust + body rates, rotor drag uncompensated
nodes:
  controller:
    parameters:
      rotor_drag: [0.0, 0.0, 0.0]
      use_force_estimator: false
# the drag (0.14 /s x 0.63 m/s = 0.09 m/s^2) against the thesis gains' soft position loop
# (k_p = 0.425 /s^2) leaves a lag of decimetres: this scenario passes when it flies, and shows it
pass_criteria:
  - mission.completed == true
  - vehicles./uav1.tracking_error.rms_m > 0.05
  - vehicles./uav1.setpoints.rate_hz > 150
