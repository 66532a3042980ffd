# SITL: two quadrotors carrying one load (thesis 2.7, Fig 2.26's system): two IRIS+ (1.442 kg)
# each behind its own emulated ArduCopter and mavlink_bridge, a 1.1 kg load on two 1.2 m
# cables, ONE tps_controller (system two_quad_load, in /uav1) flying both: the LOAD follows a
# 1 m circle at 0.5 rad/s (Fig 2.26's p_star, here 1.2 m up and with its radius ramped in over
# 4 s from the hover: the pair takes the load off the ground, so it starts at the centre),
# the cables 30 deg apart, equal shares (T1/T2 = 1). Force level -> attitude + thrust.
# They take off 2 m apart with the load lying between them; the cables tauten at 0.66 m and
# the load is lifted (pulling the vehicles inwards); at 2.2 m the controller holds the load,
# then flies it. At Fig 2.26's 30 deg the vehicles fly 0.62 m apart (2 L sin 15 deg): an
# IRIS+ spans 0.55 m, so a lab would widen cable_angle_deg; the model plant has no contact.
#   tps_sitl run config/scenarios/two_quadrotors_load.yaml
description: two quadrotors, one load (2.7), one controller; the load on a 1 m circle
vehicles:
  - name: uav1
    initial_position: [-1.0, 0.0, 0.0]
  - name: uav2
    initial_position: [1.0, 0.0, 0.0]
    controller: uav1                   # flown by the one controller in /uav1
real_time_factor: 1.0
lock_step: true
nodes:
  plant:
    executable: sil_plant
    params_file: config/sil_plant_quadrotor.yaml
    parameters:
      backend: model
      system: two_quad_load
      realism.rotor_drag: [0.0, 0.0, 0.0]   # the 2.7 law has no drag model
      load.mass: 1.1
      load.cable_length: 1.2
      ardupilot.GUID_OPTIONS: 8.0      # bit 3: SET_ATTITUDE_TARGET thrust is thrust
      ardupilot.ATC_ANGLE_BOOST: 0.0
      ardupilot.MOT_THST_HOVER: 0.6    # between M g and (M + m/2) g over thrust_max: the take-off lifts half the load
      inner.attitude_model: first_order
      inner.k_theta_bar: 20.0
  mocap:
    executable: mocap_ingest
    params_file: config/mocap_ingest.yaml
    parameters:
      stale_timeout_s: 0.3
      bodies: [uav1, uav2, load]
      output_namespaces: [uav1, uav2, load]
      body_offset:
        uav2: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
  controller:
    executable: tps_controller
    params_file: config/controller_two_quad_load.yaml
    namespace: /uav1
    parameters:
      odom_timeout_s: 0.3
      max_future_s: 0.1
      trajectory.center: [0.0, 0.0, 1.2]
      trajectory.ramp_time: 4.0
  bridge:
    executable: mavlink_bridge
    params_file: config/mavlink_bridge.yaml
    per_vehicle: true
    parameters:
      setpoint_path: attitude
      extnav.message: both
      thrust.max_thrust_n: 28.29       # = the plant's vehicle.thrust_max
      poll_rate_hz: 100.0
      failsafe.mocap_timeout_s: 1.0
      failsafe.link_timeout_s: 5.0
      setpoint_max_age_s: 0.3
mission:
  - {step: wait_heartbeat, timeout_s: 60}
  - {step: wait_external_nav, timeout_s: 30}
  - {step: arm, timeout_s: 20}
  - {step: takeoff, z: 2.2, hold_above_m: 2.1, timeout_s: 40}
  - {step: start_trajectory, vehicle: uav1, not_before_s: 30.0, timeout_s: 60}
  - {step: wait, vehicle: uav2, until_s: 30.0}   # uav2 flies from uav1's start: one fly window
  - {step: fly, duration_s: 40}
  # the controller lands the LOAD (land_z 0, the cables kept at 30 deg); the autopilots' LAND
  # only once it is down: the vehicles are L cos 15 deg = 1.16 m above it. Earlier, ArduPilot's
  # position hold lets the cables' pull draw the vehicles together (0.62 -> 0.39 m at 1.4 m).
  - {step: land, z: 1.18, tolerance_m: 0.03, timeout_s: 60}
  - {step: disarm, timeout_s: 40}
record:
  topics: [/uav1/odom, /uav2/odom, /load/odom, /uav1/setpoint/force, /uav2/setpoint/force,
           /uav1/controller/state, /uav1/controller/status, /uav1/controller/abort,
           /uav1/tracking_lost, /uav2/tracking_lost, /load/tracking_lost,
           '/{vehicle}/mavlink/failsafe', '/{vehicle}/mavlink/mode', '/{vehicle}/mavlink/armed']
report:
  settle_time_s: 20.0
pass_criteria:
  - mission.completed == true
  # the load: in process with the same attitude-loop model (2.5.26) and the 10 ms delay 40.4 mm
  # (test_sitl_flights); the thesis's loop (force instant, no delay) 1.6 mm
  - vehicles./uav1.tracking_error.rms_m < 0.06
  # in flight the law keeps them 2 L sin(theta*/2) = 0.62 m apart; the take-off's pull-in
  # stops at 0.84 m
  - group.min_separation_m > 0.5
