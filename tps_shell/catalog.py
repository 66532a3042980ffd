"""The index of every node's parameter table: what docs/nodes/*.md and the bad-parameter
test are generated from (no rclpy; nodes never import this module).

    python -m tps_shell.catalog --write     # regenerate docs/nodes/<executable>.md
    python -m tps_shell.catalog --check     # exit 1 when a page is out of date

Each entry names the console script, where its table lives, the parameter file of config/
it is started with, and whether the table is ROS parameters (``--ros-args -p``) or
command-line options (the bag tools).
"""
from __future__ import annotations

import argparse
import importlib
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs" / "nodes"


@dataclass(frozen=True)
class NodeEntry:
    executable: str
    module: str           # the node's module (docs link)
    summary: str
    tables: Callable      # () -> {section title: specs}
    config: str = ""      # config/ file the node is started with ('' = none needed)
    cli: bool = False     # the specs are command-line options, not ROS parameters

    def specs(self) -> list:
        return [s for specs in self.tables().values() for s in specs]


def _attr(path: str):
    module, _, name = path.rpartition(".")
    return getattr(importlib.import_module(module), name)


def _controller_tables():
    from tps_control.app.config import COMMON_PARAMS, TRAJECTORY_PARAMS
    from tps_control.app.systems import REGISTRY
    tables = {"common": COMMON_PARAMS}
    for name, adapter in REGISTRY.items():
        if adapter.params:
            tables[f"system: {name}"] = adapter.params
    tables["trajectory"] = TRAJECTORY_PARAMS
    return tables


def _mocap_tables():
    from tps_sim_bridge.mocap.params import SPECS, body_offset_spec
    return {"parameters": SPECS, "per body (one per name in bodies)": (body_offset_spec("<body>"),)}


NODES = (
    NodeEntry("tps_controller", "tps_control.node", "the TPS controllers of Chapter 2: odometry in, "
              "setpoints out", _controller_tables, "config/controller_quadrotor.yaml"),
    NodeEntry("mocap_ingest", "tps_sim_bridge.nodes.mocap_ingest", "motion capture -> odometry, "
              "tracking_lost, diagnostics", _mocap_tables, "config/mocap_ingest.yaml"),
    NodeEntry("mavlink_bridge", "tps_sim_bridge.nodes.mavlink_bridge", "setpoints and mocap -> "
              "ArduPilot over MAVLink, telemetry back",
              lambda: {"parameters": _attr("tps_sim_bridge.mavlink.config.SPECS")},
              "config/mavlink_bridge.yaml"),
    NodeEntry("sil_plant", "tps_sim_bridge.nodes.sil_plant", "the SIL vehicle: physics, emulated "
              "ArduCopter, simulated mocap, /clock",
              lambda: {"parameters": _attr("tps_sim_bridge.sil.plant_params.specs")()},
              "config/sil_plant_quadrotor.yaml"),
    NodeEntry("sync_agent", "tps_sync.node", "one agent of a synchronizing group (thesis 3.3): own "
              "odometry and the neighbours' attitudes in, body-rate setpoints out",
              lambda: {"parameters": _attr("tps_sync.agent.SPECS")}, "config/sync_agent.yaml"),
    NodeEntry("tps_ping", "tps_sim_bridge.nodes.ping", "DDS round-trip check between two "
              "processes or machines",
              lambda: {"parameters": _attr("tps_sim_bridge.nodes.ping.SPECS")}, "config/ping.yaml"),
    NodeEntry("bag_record", "tps_sim_bridge.nodes.bag_record", "record topics to a rosbag2 bag "
              "(MCAP or SQLite3)",
              lambda: {"options": _attr("tps_sim_bridge.nodes.bag_record.OPTIONS")}, cli=True),
    NodeEntry("bag_replay", "tps_sim_bridge.nodes.bag_replay", "replay a bag, or shadow-run the "
              "controller against it",
              lambda: {"options": _attr("tps_sim_bridge.nodes.bag_replay.OPTIONS")}, cli=True),
)


def page(entry: NodeEntry) -> str:
    from tps_shell.params import reference_page
    how = ("Command-line options (`--name value`; a bad value exits 2 naming it)." if entry.cli else
           f"ROS parameters, all read-only: set them in a YAML file (`--ros-args --params-file "
           f"{entry.config or 'FILE'}`) or with `-p name:=value`. A bad or missing value stops "
           f"the node with exit code 2 and a message naming the parameter.")
    intro = (f"`{entry.executable}`: {entry.summary}. Code: `{entry.module}`; behaviour, topics "
             f"and services: [the interface table](../interfaces.md).\n\n{how}")
    return reference_page(entry.executable, intro, entry.tables())


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m tps_shell.catalog")
    p.add_argument("--write", action="store_true", help="regenerate docs/nodes/*.md")
    p.add_argument("--check", action="store_true", help="exit 1 when a page is out of date")
    a = p.parse_args(argv)
    stale = []
    for entry in NODES:
        path = DOCS / f"{entry.executable}.md"
        text = page(entry) + "\n"
        if path.exists() and path.read_text() == text:
            continue
        stale.append(path)
        if a.write:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text)
    for path in stale:
        print(f"{'wrote' if a.write else 'out of date'}: {path.relative_to(ROOT)}")
    return 1 if stale and a.check else 0


if __name__ == "__main__":
    sys.exit(main())
