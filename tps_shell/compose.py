"""``tps_compose``: several tps_lab nodes in one process on one executor (composition).

    tps_compose --node mocap_ingest config/mocap_ingest.yaml \\
                --node tps_controller config/controller_quadrotor.yaml /uav1 \\
                --node mavlink_bridge config/mavlink_bridge.yaml /uav1 [--ros-args ...]

Each ``--node EXECUTABLE PARAMS_FILE [NAMESPACE]`` builds that console script's node with
its own parameter file and namespace (node-local ``--ros-args``, as a ROS 2 component
container loads components), and all of them spin on the node shell's one executor: one
process, one DDS participant, no process switches between them. Names, topics, services,
parameters and exit codes are those of the separate processes; a bad parameter of any node
stops the whole process with that node's message and code. Composable:
:data:`COMPOSABLE`. The separate-process form stays the default (``tps_sitl`` composes
only when a scenario or ``--compose`` asks for it).
"""
from __future__ import annotations

import argparse
import importlib
import sys
from typing import List, Optional

from tps_shell.runtime import run_nodes

# executable -> (module, {start failure other than a bad parameter: exit code name})
COMPOSABLE = {
    "mocap_ingest": ("tps_sim_bridge.nodes.mocap_ingest", {}),
    "tps_controller": ("tps_control.node", {}),
    "mavlink_bridge": ("tps_sim_bridge.nodes.mavlink_bridge", {"LinkError": "EXIT_LINK"}),
    "sync_agent": ("tps_sync.node", {}),
}


def parse_args(argv: List[str]):
    p = argparse.ArgumentParser(prog="tps_compose", description="Run several tps_lab nodes in one "
                                "process on one executor.")
    p.add_argument("--node", nargs="+", action="append", required=True,
                   metavar=("EXECUTABLE", "PARAMS_FILE [NAMESPACE]"),
                   help=f"a node to load: one of {', '.join(COMPOSABLE)}, its parameter file, and "
                   "optionally its namespace (e.g. /uav1)")
    a = p.parse_args(argv)
    for spec in a.node:
        if spec[0] not in COMPOSABLE:
            p.error(f"--node {spec[0]}: not composable (one of {', '.join(COMPOSABLE)})")
        if len(spec) not in (2, 3):
            p.error(f"--node {' '.join(spec)}: needs EXECUTABLE PARAMS_FILE [NAMESPACE]")
        if len(spec) == 3 and not spec[2].startswith("/"):
            p.error(f"--node {' '.join(spec)}: the namespace must start with '/'")
    return a


def node_args(params_file: str, namespace: Optional[str]) -> list:
    args = ["--ros-args", "--params-file", params_file]
    if namespace:
        args += ["-r", f"__ns:={namespace}"]
    return args


def main(argv: Optional[List[str]] = None) -> int:
    from rclpy.utilities import remove_ros_args

    argv = sys.argv if argv is None else ["tps_compose", *argv]
    args = parse_args(remove_ros_args(argv)[1:])
    makers, failures = [], {}
    for exe, params_file, *ns in args.node:
        module_name, fail_names = COMPOSABLE[exe]
        module = importlib.import_module(module_name)
        cls, _ = module.make_node_class()
        failures.update({getattr(module, e): getattr(module, c) for e, c in fail_names.items()})
        makers.append(lambda cls=cls, a=node_args(params_file, ns[0] if ns else None): cls(cli_args=a))
    return run_nodes("tps_compose", makers, argv, start_failures=failures)


if __name__ == "__main__":
    sys.exit(main())
