# SITL: quadrotor_circle_thrust_rates.yaml on the MuJoCo physics backend (real ground contacts, RK4).
#   tps_sitl run config/scenarios/quadrotor_circle_thrust_rates_mujoco.yaml
base: quadrotor_circle_thrust_rates.yaml
description: quadrotor_circle_thrust_rates on MuJoCo
nodes:
  plant:
    parameters:
      backend: mujoco
