# SITL: slung_load_circle.yaml on the MuJoCo physics backend (tendon cable, real ground contacts).
#   tps_sitl run config/scenarios/slung_load_circle_mujoco.yaml
base: slung_load_circle.yaml
description: slung_load_circle on MuJoCo
nodes:
  plant:
    parameters:
      backend: mujoco
