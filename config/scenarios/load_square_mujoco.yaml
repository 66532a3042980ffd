# SITL: load_square.yaml on the MuJoCo physics backend (tendon cable, real ground contacts).
#   tps_sitl run config/scenarios/load_square_mujoco.yaml
base: load_square.yaml
description: load_square on MuJoCo
nodes:
  plant:
    parameters:
      backend: mujoco
