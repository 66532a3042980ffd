"""tps_sync: attitude synchronization of thesis Chapter 3 (no rclpy in this package's laws).

Stable public API (numpy in, numpy out; each law takes only agent i's measurements):

    from tps_sync import so3_rates, s2_rates, s2_torque, Graph, roa_cone_deg

``graphs`` (3.2.3: Graph, Digraph, SwitchingSchedule, dwell times), ``kinematic`` (3.3),
``torque`` (3.4: distances, edge errors, torque laws), ``analysis`` (Lyapunov functions,
regions of attraction, equilibria), ``simulate`` (the figures' group simulations).
"""
from tps_sync.analysis import roa_cone_deg
from tps_sync.graphs import Digraph, Graph, SwitchingSchedule
from tps_sync.kinematic import consensus_rates, s2_rates, so3_rates
from tps_sync.torque import Distance, linear, s2_torque, tan_squared

__all__ = ["Digraph", "Distance", "Graph", "SwitchingSchedule", "consensus_rates", "linear",
           "roa_cone_deg", "s2_rates", "s2_torque", "so3_rates", "tan_squared"]
