# SITL: thesis 2.5.7 circle experiment (Fig 2.17) with the saturated law with integral
# action ((2.5.10)-(2.5.11)): IRIS+ with a 0.145 kg block on a 0.9 m cable; the LOAD flies a
# 1.04 m circle at 0.1 rev/s around (0, 0, 0.5). The emulated ArduCopter's attitude loop is
# the delay Theorem 2.5.3 is about.
#   tps_sitl run config/scenarios/load_circle.yaml
description: 2.5.7 load circle, saturated law
vehicle: uav1
# lock-step (tps_sim_bridge/sil/lockstep.py): the plant applies the setpoint of each mocap frame at
# capture + 10 ms and waits for it, so the result does not depend on the machine's load: it
# runs at real_time_factor when the nodes keep up, slower when they do not. `tps_sitl run ...
# --real-time` flies it paced by the wall clock alone (for latency and jitter figures).
real_time_factor: 1.0
lock_step: true
nodes:
  plant:
    executable: sil_plant
    params_file: config/sil_plant_quadrotor.yaml
    parameters:
      backend: model
      system: slung_load
      realism.rotor_drag: [0.0, 0.0, 0.0]   # the load laws (2.4, 2.5) have no drag model: not yet
      load.mass: 0.145
      load.cable_length: 0.9
      ardupilot.GUID_OPTIONS: 8.0
      ardupilot.ATC_ANGLE_BOOST: 0.0
      ardupilot.MOT_THST_HOVER: 0.55   # (M + m) g / thrust_max: the take-off lifts the load too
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
    params_file: config/controller_slung_load_saturated.yaml
    namespace: /uav1
    parameters:
      odom_timeout_s: 0.3              # 3x config/'s, as stale_timeout_s above
      max_future_s: 0.1
  bridge:
    executable: mavlink_bridge
    params_file: config/mavlink_bridge.yaml
    namespace: /uav1
    parameters:
      setpoint_path: attitude
      extnav.message: both
      thrust.max_thrust_n: 28.29
      poll_rate_hz: 100.0              # incoming MAVLink: telemetry and ACKs
      failsafe.mocap_timeout_s: 1.0    # 2x config/'s, as stale_timeout_s above
      failsafe.link_timeout_s: 5.0     # HEARTBEAT is 1 Hz of sim time: 5 s of wall at a lock-step pace of 0.2 (config/: 2)
      setpoint_max_age_s: 0.3
mission:
  - {step: wait_heartbeat, timeout_s: 60}
  - {step: wait_external_nav, timeout_s: 30}
  - {step: arm, timeout_s: 20}
  - {step: takeoff, z: 1.4, timeout_s: 30}
  - {step: start_trajectory}
  - {step: fly, duration_s: 40}
  - {step: land, z: 0.9, timeout_s: 40}   # the vehicle is L above the landed load
  - {step: disarm, timeout_s: 40}
record:
  topics: [/uav1/odom, /load/odom, /uav1/setpoint/force, /uav1/controller/state,
           /uav1/controller/status, /uav1/controller/abort, /uav1/tracking_lost, /load/tracking_lost,
           /uav1/mavlink/failsafe, /uav1/mavlink/mode, /uav1/mavlink/armed]
report:
  settle_time_s: 20.0
pass_criteria:
  - mission.completed == true
  - vehicles./uav1.tracking_error.rms_m < 0.15
  - vehicles./uav1.cable_angles.std_max_deg < 5.0
