# SITL: load_circle.yaml on the MuJoCo physics backend (tendon cable, real ground contacts).
#   tps_sitl run config/scenarios/load_circle_mujoco.yaml
base: load_circle.yaml
description: load_circle on MuJoCo
nodes:
  plant:
    parameters:
      backend: mujoco
