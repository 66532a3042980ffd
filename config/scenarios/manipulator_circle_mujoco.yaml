# SITL: manipulator_circle.yaml on the MuJoCo physics backend (the manipulator a child body on a
# ball joint, real ground contacts under a gear taller than the bar).
#   tps_sitl run config/scenarios/manipulator_circle_mujoco.yaml
base: manipulator_circle.yaml
description: manipulator_circle on MuJoCo
nodes:
  plant:
    parameters:
      backend: mujoco
