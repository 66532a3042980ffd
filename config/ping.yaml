# tps_ping: round-trip check of the ROS 2 stack and DDS discovery (see docs/machines.md).
#   pong side: tps_ping --ros-args --params-file config/ping.yaml -r __ns:=/uav1 -p role:=pong
#   ping side: tps_ping --ros-args --params-file config/ping.yaml -r __ns:=/uav1
# '/**' applies to any node name and namespace.
/**:
  ros__parameters:
    role: ping                 # 'ping' (send, measure) or 'pong' (echo)
    topic_prefix: ""           # '' -> <ns>/ping and <ns>/pong
    rate_hz: 20.0              # pings per second, (0, 1000]
    count: 20                  # pings before exit; 0 = until SIGINT/SIGTERM
    payload: tps_lab           # carried in header.frame_id, echoed back
    discovery_timeout_s: 10.0  # give up (exit 3) without a matched pong
    reply_timeout_s: 2.0       # wait for outstanding echoes after the last ping
