"""Scenario files: every shipped one loads and builds; bad fields are named; the builder's rules."""
import copy
from pathlib import Path

import pytest
import yaml

from tps_sim_bridge.sitl import scenario as sc

REPO = Path(__file__).resolve().parents[2]
SCENARIOS = sorted((REPO / 'config' / 'scenarios').glob('*.yaml'))
BASE = REPO / 'config' / 'scenarios' / 'quadrotor_circle_force.yaml'


def test_the_thesis_scenarios_are_there():
    names = {p.stem for p in SCENARIOS}
    wanted = {'quadrotor_circle_force', 'quadrotor_circle_thrust_rates', 'slung_load_circle',
              'load_hover_pushes', 'load_square', 'load_circle', 'quadrotor_mocap_dropout',
              'manipulator_circle'}
    assert wanted <= names
    for n in wanted - {'quadrotor_mocap_dropout'}:
        assert f'{n}_mujoco' in names, n


@pytest.mark.parametrize('path', SCENARIOS, ids=lambda p: p.stem)
def test_every_scenario_loads_and_builds(path):
    scn = sc.load(path)
    assert scn.name == path.stem
    ports = {p: 40000 + i for i, p in enumerate(sc.link_names(scn))}
    specs = sc.build_nodes(scn, REPO, ports)
    by_exe = {s.executable: s for s in specs}
    plant = by_exe['sil_plant']
    bridges = [s for s in specs if s.executable == 'mavlink_bridge']
    # the MAVLink wiring: the plant sends each vehicle's link to the port its bridge listens on
    outs = plant.parameters.get('mavlink.udp_outs') or [plant.parameters['mavlink.udp_out']]
    assert outs == [f'127.0.0.1:{40000 + i}' for i in range(len(scn.vehicle_names))]
    if not bridges:                  # the torque stands: the plant's torque input, no autopilot in the loop
        assert plant.parameters['torque_topic_format'] and plant.parameters['system'] == 'attitude_stand'
        return
    bridge = bridges[0]
    assert [b.parameters['connection.url'] for b in bridges] == [f'udpin:{o}' for o in outs]
    assert [b.namespace for b in bridges] == [f'/{v}' for v in scn.vehicle_names]
    assert plant.parameters['mavlink.tcp_port'] == 0
    assert plant.parameters['real_time_factor'] == scn.real_time_factor
    for s in specs:   # the clock source alone runs on its own time
        assert s.parameters.get('use_sim_time', False) is (s.executable != 'sil_plant'), s.name
    takeoff = [st for st in scn.mission if st.kind == 'takeoff']
    if takeoff:                      # (stands do not take off)
        assert bridge.parameters['takeoff_altitude_m'] == takeoff[0].z
    backend = 'mujoco' if path.stem.endswith('_mujoco') else 'model'
    assert plant.parameters['backend'] == backend
    # the controller's system matches the plant's
    ctrl = by_exe.get('tps_controller') or by_exe['sync_agent']
    if ctrl.executable == 'tps_controller':
        assert (plant.parameters['system'] == 'slung_load') == ctrl.parameters['system'].startswith('slung_load')
        assert (plant.parameters['system'] == 'manipulator') == (ctrl.parameters['system'] == 'manipulator')
    else:                            # the sync agents fly stands
        assert plant.parameters['system'] == 'attitude_stand'


def test_generated_params_file_round_trips(tmp_path):
    scn = sc.load(REPO / 'config' / 'scenarios' / 'load_hover_pushes.yaml')
    specs = sc.build_nodes(scn, REPO, {'plant': 40100}, speed=3.0)
    ctrl = next(s for s in specs if s.executable == 'tps_controller')
    path = ctrl.write_params(tmp_path)
    back = sc.read_params_file(path, 'test')
    assert back == ctrl.parameters
    # null removed the circle's fields; hover's point is there; the base file is untouched
    assert back['trajectory.type'] == 'hover' and back['trajectory.position'] == [0.0, 0.0, 0.5]
    assert not any(k in back for k in ('trajectory.center', 'trajectory.radius', 'trajectory.period'))
    base = sc.read_params_file(REPO / 'config' / 'controller_slung_load_saturated.yaml', 'test')
    assert base['trajectory.type'] == 'circle'
    plant = next(s for s in specs if s.executable == 'sil_plant')
    assert plant.parameters['real_time_factor'] == 3.0   # --speed
    assert plant.parameters['realism.pushes'][2] == '48.0 uav1 0.3 0.0 0.0'


def test_integer_for_a_double_stays_a_double(tmp_path):
    raw = yaml.safe_load(BASE.read_text())
    raw['nodes']['plant']['parameters']['ardupilot.GUID_OPTIONS'] = 8
    p = tmp_path / 's.yaml'
    p.write_text(yaml.safe_dump(raw, sort_keys=False))
    plant = sc.build_nodes(sc.load(p), REPO, {'plant': 1})[0]
    assert isinstance(plant.parameters['ardupilot.GUID_OPTIONS'], float)
    assert isinstance(plant.parameters['physics_rate_hz'], int)   # an int of the file stays int


def test_mocap_dropout_becomes_an_occlusion_window():
    scn = sc.load(REPO / 'config' / 'scenarios' / 'quadrotor_mocap_dropout.yaml')
    plant = sc.build_nodes(scn, REPO, {'plant': 1})[0]
    assert plant.parameters['mocap.occlusions'] == ['uav1 30.0 31.0']


def test_base_merges_mappings_and_replaces_lists(tmp_path):
    scn = sc.load(REPO / 'config' / 'scenarios' / 'quadrotor_circle_thrust_rates.yaml')
    base = sc.load(BASE)
    assert scn.mission == base.mission                 # inherited
    assert '/uav1/setpoint/thrust_rates' in scn.record_topics and '/uav1/setpoint/force' not in scn.record_topics
    ctrl = next(n for n in scn.nodes if n.name == 'controller')
    assert ctrl.parameters == {'output_level': 'thrust_rates', 'odom_timeout_s': 0.3, 'max_future_s': 0.1}
    assert ctrl.params_file == 'config/controller_quadrotor.yaml'   # merged key by key
    a, b = tmp_path / 'a.yaml', tmp_path / 'b.yaml'
    a.write_text('base: b.yaml\n')
    b.write_text('base: a.yaml\n')
    with pytest.raises(sc.ScenarioError, match='circular'):
        sc.load(a)


def _mutate(tmp_path, fn):
    raw = yaml.safe_load(BASE.read_text())
    fn(raw)
    p = tmp_path / 'bad.yaml'
    p.write_text(yaml.safe_dump(raw, sort_keys=False))
    return p


BAD = [
    (lambda r: r.pop('vehicle'), 'vehicle: must be a namespace name'),
    (lambda r: r.update(speed=2), 'speed: unknown key'),
    (lambda r: r.update(real_time_factor=-1), 'real_time_factor: must be a number > 0'),
    (lambda r: r['mission'][3].update(timeout_s='x'), "mission[3].timeout_s: must be a number > 0, got 'x'"),
    (lambda r: r['mission'][3].pop('z'), 'mission[3].z: required by step takeoff'),
    (lambda r: r['mission'][5].update(step='hover'), "mission[5].step: unknown step 'hover'"),
    (lambda r: r['mission'][5].update(speed=1.0), 'mission[5].speed: not a key of step fly'),
    (lambda r: r['mission'][3].update(hold_above_m=2.0), 'mission[3].hold_above_m: must be below z'),
    (lambda r: r['nodes']['plant'].pop('executable'), 'nodes.plant.executable: must be a console script'),
    (lambda r: r['nodes']['plant'].update(exe='x'), 'nodes.plant.exe: unknown key'),
    (lambda r: r['nodes']['controller'].update(namespace='uav1'), "nodes.controller.namespace: must be '' or like /uav1"),
    (lambda r: r['nodes']['plant']['parameters'].update(real_time_factor=3.0),
     'nodes.plant.parameters.real_time_factor: set by the runner'),
    (lambda r: r['nodes']['bridge']['parameters'].update({'connection.url': 'tcp:1.2.3.4:5760'}),
     'nodes.bridge.parameters.connection.url: set by the runner'),
    (lambda r: r['nodes']['mocap'].update(parameters={'bodies': []}),
     'nodes.mocap.parameters.bodies: an empty list has no ROS type'),
    (lambda r: r['nodes']['mocap'].update(parameters={'x': [1.0, 'a']}),
     'nodes.mocap.parameters.x: a list must hold only numbers'),
    (lambda r: r['nodes'].pop('plant'), 'nodes: needs a sil_plant node'),
    (lambda r: r.update(faults=[{'type': 'mocap_dropout', 'body': 'uav1', 'start_s': 5.0}]),
     'faults[0].duration_s: must be a number > 0, got None'),
    (lambda r: r.update(faults=[{'type': 'wind'}]), 'faults[0].type: must be one of mocap_dropout'),
    (lambda r: r.update(record={'topics': ['uav1/odom']}), 'record.topics: must be a non-empty list of absolute'),
    (lambda r: r.update(pass_criteria=[]), 'pass_criteria: must be a non-empty list'),
    (lambda r: r.update(pass_criteria=['rms ~~ 3']), "pass_criteria[0]: 'rms ~~ 3' is neither"),
    (lambda r: r.update(pass_criteria=['a.b < x']), "pass_criteria[0]: 'a.b < x': 'x' is not a number"),
    (lambda r: r['report'].update(b_true=['a']), 'report.b_true[0]: must be a finite number'),
]


@pytest.mark.parametrize('mutate,message', BAD, ids=[m for _, m in BAD])
def test_bad_fields_are_named(tmp_path, mutate, message):
    p = _mutate(tmp_path, mutate)
    with pytest.raises(sc.ScenarioError) as e:
        sc.load(p)
    assert str(e.value).startswith(f'{p}: ')
    assert message in str(e.value)


def test_bad_params_file_and_null_of_a_missing_key_are_named(tmp_path):
    p = _mutate(tmp_path, lambda r: r['nodes']['controller'].update(params_file='config/nope.yaml'))
    with pytest.raises(sc.ScenarioError, match=r'nodes.controller.params_file: cannot read .*nope.yaml'):
        sc.build_nodes(sc.load(p), REPO, {'plant': 1})
    p = _mutate(tmp_path, lambda r: r['nodes']['controller'].update(parameters={'no_such': None}))
    with pytest.raises(sc.ScenarioError, match="nodes.controller.parameters.no_such: null removes .* no 'no_such'"):
        sc.build_nodes(sc.load(p), REPO, {'plant': 1})


def test_two_plants_need_links(tmp_path):
    def two(r):
        r['nodes']['plant2'] = copy.deepcopy(r['nodes']['plant'])
    with pytest.raises(sc.ScenarioError, match='nodes.bridge.link: 2 sil_plant nodes'):
        sc.load(_mutate(tmp_path, two))

    def linked(r):
        two(r)
        r['nodes']['bridge']['link'] = 'plant2'
    scn = sc.load(_mutate(tmp_path, linked))
    specs = {s.name: s for s in sc.build_nodes(scn, REPO, {'plant': 41000, 'plant2': 41001})}
    assert specs['bridge'].parameters['connection.url'] == 'udpin:127.0.0.1:41001'


def test_lock_step_and_compose_keys(tmp_path):
    base = REPO / 'config' / 'scenarios' / 'quadrotor_circle_force.yaml'
    scn = sc.load(base)
    assert scn.lock_step and scn.lock_step_delay_s == 0.010
    specs = sc.build_nodes(scn, REPO, {'plant': 1})
    plant = specs[0]
    assert plant.parameters['lock_step.enabled'] is True and plant.parameters['lock_step.delay_s'] == 0.010
    assert sc.build_nodes(scn, REPO, {'plant': 1}, lock_step=False)[0].parameters.get('lock_step.enabled') is None
    # composing: the three composable nodes in one process where the first of them stood
    p = tmp_path / 'c.yaml'
    p.write_text(f'base: {base}\ncompose: [mocap, controller, bridge]\nlock_step_delay_s: 0.02\n')
    c = sc.load(p)
    specs = sc.build_nodes(c, REPO, {'plant': 1})
    assert [s.name for s in specs] == ['plant', 'stack']
    assert [m.name for m in specs[1].members] == ['mocap', 'controller', 'bridge']
    assert specs[0].parameters['lock_step.delay_s'] == 0.02
    argv = specs[1].argv('tps_compose', [tmp_path / f'{m}.yaml' for m in ('a', 'b', 'c')])
    assert argv[:4] == ['tps_compose', '--node', 'mocap_ingest', str(tmp_path / 'a.yaml')]
    assert '/uav1' in argv
    for bad, field in (('compose: [nope]', 'compose[0]'), ('compose: [plant]', 'compose[0]'),
                       ('lock_step: 1', 'lock_step'), ('lock_step_delay_s: 0', 'lock_step_delay_s')):
        p.write_text(f'base: {base}\n{bad}\n')
        with pytest.raises(sc.ScenarioError, match=field.replace('[', r'\[').replace(']', r'\]')):
            sc.load(p)


def test_lock_step_refuses_a_timer_triggered_controller(tmp_path):
    base = REPO / 'config' / 'scenarios' / 'quadrotor_circle_force.yaml'
    p = tmp_path / 't.yaml'
    p.write_text(f'base: {base}\nnodes:\n  controller:\n    parameters:\n      trigger: timer\n')
    with pytest.raises(sc.ScenarioError, match='lock_step needs trigger: odometry'):
        sc.build_nodes(sc.load(p), REPO, {'plant': 1})
    assert sc.build_nodes(sc.load(p), REPO, {'plant': 1}, lock_step=False)


TWO = REPO / 'config' / 'scenarios' / 'two_quadrotors_circle.yaml'


def test_a_vehicles_scenario_instantiates_its_templates_per_vehicle():
    scn = sc.load(TWO)
    assert scn.vehicle_names == ['uav1', 'uav2'] and scn.vehicle == 'uav1'
    specs = sc.build_nodes(scn, REPO, {'plant.uav1': 40000, 'plant.uav2': 40001})
    names = [s.name for s in specs]
    assert names == ['plant', 'mocap', 'controller_uav1', 'controller_uav2', 'bridge_uav1', 'bridge_uav2']
    by = {s.name: s for s in specs}
    assert by['controller_uav2'].parameters['trajectory.phase'] == pytest.approx(3.141592653589793)
    assert by['controller_uav1'].parameters['trajectory.phase'] == 0.0       # the params_file's
    plant = by['plant'].parameters
    assert plant['vehicle_names'] == ['uav1', 'uav2']
    assert plant['vehicle.initial_positions'] == [1.0, 0.0, 0.0, -1.0, 0.0, 0.0]
    assert '/uav2/odom' in scn.record_topics and '/uav1/mavlink/armed' in scn.record_topics
    assert all('{vehicle}' not in t for t in scn.record_topics)


def _two(tmp_path, **changes):
    raw = yaml.safe_load(TWO.read_text())
    for k, v in changes.items():
        if v is None:
            raw.pop(k, None)
        else:
            raw[k] = v
    p = tmp_path / 'two.yaml'
    p.write_text(yaml.safe_dump(raw))
    return p


def test_vehicle_steps_and_bad_vehicles_are_named(tmp_path):
    raw = yaml.safe_load(TWO.read_text())
    mission = raw['mission'] + [{'step': 'wait', 'duration_s': 1.0, 'vehicle': 'uav2'}]
    scn = sc.load(_two(tmp_path, mission=mission))
    assert len(scn.mission_of('uav2')) == len(scn.mission_of('uav1')) + 1
    with pytest.raises(sc.ScenarioError, match=r'mission\[8\]\.vehicle'):
        sc.load(_two(tmp_path, mission=raw['mission'] + [{'step': 'wait', 'duration_s': 1.0, 'vehicle': 'uav9'}]))
    with pytest.raises(sc.ScenarioError, match="either 'vehicle' or 'vehicles'"):
        sc.load(_two(tmp_path, vehicle='uav1'))
    with pytest.raises(sc.ScenarioError, match=r'vehicles\[1\]\.name'):
        sc.load(_two(tmp_path, vehicles=[{'name': 'uav1', 'initial_position': [0, 0, 0]}] * 2))
    with pytest.raises(sc.ScenarioError, match=r'vehicles\[0\]\.initial_position'):
        sc.load(_two(tmp_path, vehicles=[{'name': 'a', 'initial_position': [0, 0]},
                                         {'name': 'b', 'initial_position': [1, 0, 0]}]))
    nodes = raw['nodes']
    nodes['bridge']['per_vehicle'] = False
    with pytest.raises(sc.ScenarioError, match=r'nodes\.bridge\.per_vehicle: .* a bridge per vehicle'):
        sc.load(_two(tmp_path, nodes=nodes))
    one = yaml.safe_load(TWO.read_text())
    one['vehicle'] = 'uav1'
    del one['vehicles']
    p = tmp_path / 'one.yaml'
    p.write_text(yaml.safe_dump(one))
    with pytest.raises(sc.ScenarioError, match="per_vehicle: needs 'vehicles'"):
        sc.load(p)


def test_one_controller_for_two_vehicles():
    """two_quadrotors_load.yaml: uav2 is flown by the controller in /uav1 (its controller/*
    calls and status go there); a bridge per vehicle, one controller node."""
    scn = sc.load(REPO / 'config' / 'scenarios' / 'two_quadrotors_load.yaml')
    assert scn.controller_namespace('uav2') == '/uav1' and scn.controller_namespace('uav1') == '/uav1'
    specs = sc.build_nodes(scn, REPO, {'plant.uav1': 40000, 'plant.uav2': 40001})
    by = {s.name: s for s in specs}
    assert [s.name for s in specs if s.executable == 'tps_controller'] == ['controller']
    assert by['controller'].namespace == '/uav1' and {'bridge_uav1', 'bridge_uav2'} <= set(by)


def test_a_controller_that_is_no_vehicle_is_named(tmp_path):
    raw = yaml.safe_load(TWO.read_text())
    raw['vehicles'][1]['controller'] = 'uav7'
    with pytest.raises(sc.ScenarioError, match=r"vehicles\[1\]\.controller: 'uav7' is not a vehicle"):
        sc.load(_two(tmp_path, vehicles=raw['vehicles']))
