# SITL: the thesis quadrotor circle (1 m radius, 10 s period, 1 m altitude; Section 2.3 and
# Fig 2.8's reference) flown by tps_controller at the FORCE level: the bridge turns the
# desired world force into a SET_ATTITUDE_TARGET (attitude + thrust) for the emulated
# ArduCopter, whose attitude/rate loops, MAVLink link and the simulated mocap (0.5 mm noise,
# 5 ms latency) are in the loop.
#   tps_sitl run config/scenarios/quadrotor_circle_force.yaml
description: quadrotor circle, force level -> attitude + thrust setpoints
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
      system: quadrotor
      ardupilot.GUID_OPTIONS: 8.0      # bit 3: SET_ATTITUDE_TARGET thrust is thrust
      ardupilot.ATC_ANGLE_BOOST: 0.0   # the controller's thrust is already the full force
  mocap:
    executable: mocap_ingest
    params_file: config/mocap_ingest.yaml
    parameters:
      # 3x config/'s: in a --real-time run a descheduled process looks like a mocap outage in
      # sim time (lock-step keeps the plant within 50 ms of the chain). On hardware keep config/'s.
      stale_timeout_s: 0.3
  controller:
    executable: tps_controller
    params_file: config/controller_quadrotor.yaml
    namespace: /uav1
    parameters:
      output_level: force
      odom_timeout_s: 0.3              # 3x config/'s, as stale_timeout_s above
      max_future_s: 0.1
  bridge:
    executable: mavlink_bridge
    params_file: config/mavlink_bridge.yaml
    namespace: /uav1
    parameters:
      setpoint_path: attitude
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
  - {step: start_trajectory}
  - {step: fly, duration_s: 40}
  - {step: land, timeout_s: 40}
  - {step: disarm, timeout_s: 40}
record:
  topics: [/uav1/odom, /uav1/setpoint/force, /uav1/controller/state, /uav1/controller/status,
           /uav1/controller/abort, /uav1/tracking_lost, /uav1/mavlink/failsafe, /uav1/mavlink/mode,
           /uav1/mavlink/armed]
report:
  settle_time_s: 30.0                  # the in-process figure's window: [30, 40] s
# At the force level the thrust direction follows ArduCopter's attitude loop (ATC_ANG_P 4.5,
# a ~0.22 s lag): on this 0.63 m/s circle the vehicle trails the reference by about
# R w / k = 0.14 m (measured 0.11 m RMS); the thrust_rates variant avoids that loop.
pass_criteria:
  - mission.completed == true
  - vehicles./uav1.tracking_error.rms_m < 0.15
  - vehicles./uav1.tracking_error.max_m < 0.2
  - vehicles./uav1.setpoints.rate_hz > 150
