# SITL: quadrotor_circle_force.yaml on the MuJoCo physics backend (real ground contacts, RK4).
#   tps_sitl run config/scenarios/quadrotor_circle_force_mujoco.yaml
base: quadrotor_circle_force.yaml
description: quadrotor_circle_force on MuJoCo
nodes:
  plant:
    parameters:
      backend: mujoco
