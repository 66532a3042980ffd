"""sil_plant builds every registered backend behind the realism chain from its parameters."""
import pytest
import rclpy

from tps_sim_bridge.plant.realism import VehicleRealism
from tps_shell.params import ConfigError
from tps_sim_bridge.nodes.sil_plant import make_node_class


def build(ros_env, *params):
    SilPlantNode, _ = make_node_class()
    ctx = rclpy.Context()
    args = ['--ros-args', '-p', 'mavlink.tcp_port:=0'] + [a for p in params for a in ('-p', p)]
    rclpy.init(args=args, context=ctx, domain_id=int(ros_env['ROS_DOMAIN_ID']))
    try:
        node = SilPlantNode(context=ctx)
    except ConfigError:
        rclpy.shutdown(context=ctx)
        raise
    return node, ctx


def close(node, ctx):
    node.plant.link.close()
    node.destroy_node()
    rclpy.shutdown(context=ctx)


@pytest.mark.parametrize("engine", ["model", "mujoco"])
def test_slung_load_system_with_a_push_on_the_load(ros_env, engine):
    """Vehicle and load fall freely from 30 m (disarmed: no thrust); a 0.0144 N s push on
    the load in x at t = 1.5 s is all the horizontal momentum the pair then has."""
    node, ctx = build(ros_env, f'backend:={engine}', 'system:=slung_load', 'load.mass:=0.144',
                      'load.cable_length:=0.5', 'vehicle.initial_position:=[0.0, 0.0, 30.0]',
                      'load.initial_offset:=[0.0, 0.0, -0.5]', 'realism.pushes:=["1.5 load 0.0144 0.0 0.0"]')
    try:
        plant = node.plant
        assert isinstance(plant.backend, VehicleRealism)
        assert plant.mocap.bodies == ['uav1', 'load']
        for _ in range(int(1.0 * 1200)):  # to t = 2.0 s (sim starts at 1.0)
            plant.step()
        v = plant.backend.backend.body_velocities()
        momentum_x = 1.442 * v['uav1'][0] + 0.144 * v['load'][0]
        assert momentum_x == pytest.approx(0.0144, rel=1e-3)
        assert plant.backend.vehicle().p[2] > 20.0  # still in the air
    finally:
        close(node, ctx)


def test_bad_push_and_unknown_system_are_named(ros_env):
    with pytest.raises(ConfigError, match="realism.pushes"):
        build(ros_env, 'realism.pushes:=["soon load 1 0 0"]')
    with pytest.raises(ConfigError, match="realism"):
        build(ros_env, 'realism.pushes:=["1.0 cable 1 0 0"]')
    with pytest.raises(ConfigError, match="system"):
        build(ros_env, 'system:=hexacopter')


def test_battery_sag_is_reported_in_telemetry(ros_env):
    node, ctx = build(ros_env, 'realism.battery_sag:=true', 'battery.capacity_mah:=5100.0')
    try:
        plant = node.plant
        v0 = plant.battery_state()[0]
        plant.thrust = 14.0  # as if hovering: the pack is drawn through the realism chain
        for _ in range(1200):
            plant.backend.step(plant.dt, 14.0, [0.0, 0.0, 0.0])
        v1, current, used, remaining = plant.battery_state()
        assert current > 5.0 and v1 < v0 and used > 0.0 and remaining < 100.0
    finally:
        close(node, ctx)
