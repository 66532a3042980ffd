# SITL: load_hover_pushes.yaml on the MuJoCo physics backend (tendon cable, real ground contacts).
#   tps_sitl run config/scenarios/load_hover_pushes_mujoco.yaml
base: load_hover_pushes.yaml
description: load_hover_pushes on MuJoCo
nodes:
  plant:
    parameters:
      backend: mujoco
