# mocap_ingest: motion capture -> <ns>/odom (nav_msgs/Odometry), <ns>/tracking_lost, /diagnostics.
#   mocap_ingest --ros-args --params-file config/mocap_ingest.yaml
# '/**' applies to any node name and namespace. Units SI, angles rad, R = Rz(yaw) Ry(pitch) Rx(roll).
/**:
  ros__parameters:
    source: topic                      # topic | qualisys | libmotioncapture
    bodies: [uav1]                     # rigid-body names as the mocap system names them
    output_namespaces: [uav1]          # per body: <ns>/odom, <ns>/tracking_lost, child frame <ns>/base_link
    input_topic_format: /mocap/{body}/pose   # topic source: geometry_msgs/PoseStamped per body
    world_frame_id: world
    # mocap world -> world ENU: p_W = Rrpy(world_rotation_rpy) R_up p_M + world_offset
    up_axis: z                         # 'z' (Qualisys, Vicon) or 'y' (OptiTrack default: (x,y,z) -> (x,-z,y))
    world_rotation_rpy: [0.0, 0.0, 0.0]
    world_offset: [0.0, 0.0, 0.0]
    # base_link pose in the rigid-body frame, per body: [x, y, z, roll, pitch, yaw].
    # Y-up system, rigid body created aligned with the mocap axes: roll = -1.5708.
    body_offset:
      uav1: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    latency_s: 0.0                     # topic: 0 if the driver stamps capture time
    stale_timeout_s: 0.1               # no accepted frame this long -> tracking_lost, odom stops
    recovery_frames: 10                # consecutive good frames before tracking again
    max_speed: 10.0                    # m/s, jump limit
    max_angular_rate: 20.0             # rad/s, jump limit
    position_jump_tolerance_m: 0.01
    attitude_jump_tolerance_rad: 0.05
    future_tolerance_s: 0.05           # clock offset allowed between mocap host and this one
    max_age_s: 0.5
    quaternion_norm_tolerance: 0.01
    # velocity filters (constant-acceleration Kalman; lag/noise table in docs/running.md)
    position_noise_m: 0.0005
    jerk_psd: 1000.0
    attitude_noise_rad: 0.002
    angular_jerk_psd: 1000.0
    diagnostics_period_s: 1.0
    tracking_lost_period_s: 1.0
    unknown_scan_period_s: 5.0         # a ROS graph query: ~1 ms of CPU each
    reconnect_period_s: 1.0
    qualisys:
      host: 127.0.0.1
      port: 22223
      version: "1.25"
      frames: allframes
    libmotioncapture:
      type: mock
      options: ["rigid_bodies=uav1(0,0,1,1,0,0,0)", "frequency=100"]   # key=value, passed to motioncapture.connect
