"""ROS 2 launch file for a tps_sitl scenario (full Jazzy install; `ros2 launch`).

    ros2 launch tps_lab sitl.launch.py scenario:=slung_load_circle [speed:=2.0] [mission:=true]
                                       [out:=out/slung_load_circle]

Starts the scenario's nodes exactly as ``tps_sitl run`` does: the node list and every
node's parameter file come from ``tps_sim_bridge.sitl.scenario.build_nodes`` on the same
scenario YAML (the test checks that the two agree for every scenario). With ``mission:=true``
(default) it also runs ``tps_sitl run <scenario> --attach``, which flies the mission against
these nodes, records the bag, writes the report and exits with the verdict; the launch then
shuts down. ``scenario`` is a file path or the name of a file in
share/tps_lab/config/scenarios. Set ROS_DOMAIN_ID and ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
in the shell first.
"""
import tempfile
from pathlib import Path


def share_dir() -> Path:
    """share/tps_lab of an install; the source checkout when tps_lab is not in the ament index."""
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
        try:
            return Path(get_package_share_directory('tps_lab'))
        except (PackageNotFoundError, OSError):   # OSError: AMENT_PREFIX_PATH unset
            pass
    except ImportError:
        pass
    return Path(__file__).resolve().parents[1]


def scenario_path(arg: str) -> Path:
    p = Path(arg)
    if p.suffix == '.yaml' and p.is_file():
        return p
    return share_dir() / 'config' / 'scenarios' / f'{p.stem}.yaml'


def node_entries(scenario: str, params_dir, speed=None, udp_port=None, lock_step=None, compose=None) -> list:
    """launch_ros Node keyword arguments, one dict per scenario process (no launch import); a
    composed process (tps_compose) gets its nodes' parameter files as arguments."""
    from tps_sim_bridge.sitl.processes import free_udp_port
    from tps_sim_bridge.sitl.scenario import ComposedSpec, build_nodes, link_names, load

    scn = load(scenario_path(scenario))
    ports = {p: (udp_port + i if udp_port else free_udp_port()) for i, p in enumerate(link_names(scn))}
    out = []
    for s in build_nodes(scn, share_dir(), ports, speed, lock_step, compose):
        if isinstance(s, ComposedSpec):
            out.append({'package': 'tps_lab', 'executable': s.executable, 'output': 'screen',
                        'arguments': s.compose_args(s.write_params(params_dir))})
            continue
        entry = {'package': 'tps_lab', 'executable': s.executable, 'name': None,
                 'parameters': [str(s.write_params(params_dir))], 'output': 'screen'}
        if s.namespace:
            entry['namespace'] = s.namespace
        out.append({k: v for k, v in entry.items() if v is not None})
    return out


def generate_launch_description():
    from launch import LaunchDescription
    from launch.actions import DeclareLaunchArgument, EmitEvent, OpaqueFunction, RegisterEventHandler
    from launch.event_handlers import OnProcessExit
    from launch.events import Shutdown
    from launch.substitutions import LaunchConfiguration
    from launch_ros.actions import Node

    def setup(context):
        scenario = LaunchConfiguration('scenario').perform(context)
        speed = LaunchConfiguration('speed').perform(context)
        params_dir = tempfile.mkdtemp(prefix='tps_sitl_launch_')
        actions = [Node(**e) for e in node_entries(scenario, params_dir, float(speed) if speed else None)]
        if LaunchConfiguration('mission').perform(context).lower() in ('true', '1', 'yes'):
            args = ['run', str(scenario_path(scenario)), '--attach']
            out = LaunchConfiguration('out').perform(context)
            if out:
                args += ['--out', out]
            mission = Node(package='tps_lab', executable='tps_sitl', arguments=args, output='screen')
            actions += [mission, RegisterEventHandler(OnProcessExit(
                target_action=mission, on_exit=[EmitEvent(event=Shutdown(reason='mission finished'))]))]
        return actions

    return LaunchDescription([
        DeclareLaunchArgument('scenario', description='scenario file or name in config/scenarios'),
        DeclareLaunchArgument('speed', default_value='', description="real-time factor ('' = the scenario's)"),
        DeclareLaunchArgument('mission', default_value='true', description='also fly, record and report'),
        DeclareLaunchArgument('out', default_value='', description='output directory of the mission'),
        OpaqueFunction(function=setup),
    ])
