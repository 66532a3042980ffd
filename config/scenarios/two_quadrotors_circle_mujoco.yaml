# SITL: two_quadrotors_circle.yaml on the MuJoCo physics backend (both vehicles in one MjModel).
#   tps_sitl run config/scenarios/two_quadrotors_circle_mujoco.yaml
base: two_quadrotors_circle.yaml
description: two_quadrotors_circle on MuJoCo
nodes:
  plant:
    parameters:
      backend: mujoco
