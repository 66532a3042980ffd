# SITL: Fig 2.19 through every node. An IRIS+ (1.442 kg) with a rigid manipulator on a ball joint
# at its centre of mass (L = 0.35 m, end mass 0.35 kg; thesis 2.6.6) flies the 1 m circle at
# 0.2 rev/s, 1 m up, while the manipulator swings sideways, n_star = (0, sin gamma, cos gamma),
# gamma = pi/4 cos(pi t / 5), under the decoupled law of 2.6 (tps_controller system manipulator)
# with the thrust-disturbance estimator against a constant 0.1 N thrust disturbance in the
# plant. Thrust + body rates -> SET_ATTITUDE_TARGET (the quadrotor thrust+rates path, the
# emulated ArduCopter closes the rate loop); the manipulator's torque goes to the plant's joint
# input (/uav1/joint_torque: ArduPilot has no such output).
#   tps_sitl run config/scenarios/manipulator_circle.yaml
description: Fig 2.19 quadrotor-manipulator circle with a swinging manipulator, 0.1 N thrust disturbance
vehicle: uav1
# lock-step (tps_sim_bridge/sil/lockstep.py): the plant applies the setpoint and the joint torque
# of each mocap frame at capture + 10 ms and waits for both, so the result does not depend on
# the machine's load.
real_time_factor: 1.0
lock_step: true
nodes:
  plant:
    executable: sil_plant
    params_file: config/sil_plant_quadrotor.yaml
    parameters:
      backend: model
      system: manipulator
      manipulator.length: 0.35
      manipulator.load_mass: 0.35
      manipulator.initial_direction: [0.0, 0.0, 1.0]   # hanging between the legs of the tall gear
      # the thesis's assumption: the manipulator torque does not disturb the quadrotor's rotation
      # (an actuator riding the bar on a passive joint). 'vehicle' (a motor in the joint) puts
      # -tau on the airframe, which the law does not see and ArduCopter's rate loop cannot
      # reject on this flight (in process: 0.3 m and more off, docs/sitl.md)
      manipulator.reaction: none
      realism.rotor_drag: [0.0, 0.0, 0.0]   # the manipulator law (2.6) has no drag model
      realism.thrust_disturbance: 0.1  # b of 2.6.6 (N, along body z)
      ardupilot.GUID_OPTIONS: 8.0      # bit 3: SET_ATTITUDE_TARGET thrust is thrust
      ardupilot.ATC_ANGLE_BOOST: 0.0
      ardupilot.MOT_THST_HOVER: 0.62   # (M + m) g / thrust_max: the take-off lifts the end mass too
  mocap:
    executable: mocap_ingest
    params_file: config/mocap_ingest.yaml
    parameters:
      # 3x config/'s: in a --real-time run a descheduled process looks like a mocap outage in
      # sim time (lock-step keeps the plant within 50 ms of the chain). On hardware keep config/'s.
      stale_timeout_s: 0.3
      bodies: [uav1, load]
      output_namespaces: [uav1, load]
  controller:
    executable: tps_controller
    params_file: config/controller_manipulator.yaml
    namespace: /uav1
    parameters:
      odom_timeout_s: 0.3              # 3x config/'s, as stale_timeout_s above
      max_future_s: 0.1
  bridge:
    executable: mavlink_bridge
    params_file: config/mavlink_bridge.yaml
    namespace: /uav1
    parameters:
      setpoint_path: rates
      extnav.message: both
      thrust.max_thrust_n: 28.29       # = the plant's vehicle.thrust_max
      poll_rate_hz: 100.0              # incoming MAVLink: telemetry and ACKs
      failsafe.mocap_timeout_s: 1.0    # 2x config/'s, as stale_timeout_s above
      failsafe.link_timeout_s: 5.0     # HEARTBEAT is 1 Hz of sim time: 5 s of wall at a lock-step pace of 0.2 (config/: 2)
      setpoint_max_age_s: 0.3
mission:
  - {step: wait_heartbeat, timeout_s: 60}
  - {step: wait_external_nav, timeout_s: 30}
  - {step: arm, timeout_s: 20}
  - {step: takeoff, z: 1.0, timeout_s: 30}
  - {step: reset_estimator}
  - {step: start_trajectory}
  - {step: fly, duration_s: 40}
  - {step: land, timeout_s: 40}
  - {step: disarm, timeout_s: 40}
record:
  topics: [/uav1/odom, /load/odom, /uav1/setpoint/thrust_rates, /uav1/joint_torque, /uav1/controller/state,
           /uav1/controller/status, /uav1/controller/abort, /uav1/tracking_lost, /load/tracking_lost,
           /uav1/mavlink/failsafe, /uav1/mavlink/mode, /uav1/mavlink/armed]
report:
  settle_time_s: 30.0                  # the window of the figures: [30, 40] s
  b_true: [0.1]
# in process with this plant, rate loop, mocap chain and 10 ms delay: 47 mm, |n - n*| 0.066,
# b_hat RMS error 0.057 N (the thesis loop at 200 Hz: ~12 mm; test_sitl_flights, docs/sitl.md)
pass_criteria:
  - mission.completed == true
  - vehicles./uav1.tracking_error.rms_m < 0.1
  - vehicles./uav1.orientation_error.rms < 0.15
  # b_hat swings about b with the manipulator's 10 s swing (+-0.08 N): its RMS error, not the last value
  - vehicles./uav1.estimator.rms_error_after_settle < 0.1
  - vehicles./uav1.setpoints.rate_hz > 150
