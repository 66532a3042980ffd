"""SITL scenario files: load, validate, and turn into node command lines (no rclpy).

A scenario is one YAML file (config/scenarios/<name>.yaml); the runner (``tps_sitl run``)
and the launch file (launch/sitl.launch.py) both build their node list with
:func:`build_nodes` from it, so the two cannot drift. Top-level keys:

* ``name`` (str, the file's stem by default), ``description`` (str);
* ``vehicle``: the vehicle namespace without '/' (services ``/<vehicle>/controller/*``,
  ``/<vehicle>/mavlink/*``, odometry ``/<vehicle>/odom``); or
* ``vehicles``: several vehicles in one ``sil_plant`` world, a list of {``name`` (the
  namespace), ``initial_position`` [x, y, z] (m, ENU), ``initial_rpy`` [roll, pitch, yaw]
  (rad, default level), ``controller`` (the vehicle whose namespace holds the tps_controller
  that flies this one, default its own: one controller for two vehicles sharing a load),
  ``nodes``: {node: {``parameters``: overrides for this vehicle}}}. Nodes marked ``per_vehicle: true`` are templates: one
  instance per vehicle, named ``<node>_<vehicle>``, in namespace ``/<vehicle>``, with
  ``{vehicle}`` in their string parameters replaced; the others (the plant, mocap_ingest with
  every body) are shared. The plant gets ``vehicle_names``, ``vehicle.initial_positions`` and
  one UDP link per vehicle (``mavlink.udp_outs``), each bridge its vehicle's. A mission step
  with ``vehicle: <name>`` is that vehicle's only; the others are every vehicle's, each
  vehicle running the mission on its own (a ``start_trajectory`` with ``not_before_s`` starts
  them at one sim time). Record topics with ``{vehicle}`` are recorded per vehicle;
  ``mission.completed`` is every vehicle's, ``mission.vehicles.<name>.*`` one vehicle's;
* ``real_time_factor`` (> 0): sim seconds per wall second, given to every ``sil_plant``
  (``--speed`` overrides it);
* ``lock_step`` (bool, default false) and ``lock_step_delay_s`` (default 0.01): every
  ``sil_plant`` waits for the setpoint of each mocap frame and applies it at capture +
  delay (tps_sim_bridge.sil.lockstep), so the nodes' own delays become that fixed delay and the
  flight does not depend on the machine's load: the plant runs at real_time_factor when the
  chain keeps up and slower when it does not. Needs every tps_controller on ``trigger:
  odometry`` (``--lock-step`` / ``--real-time`` override it);
* ``nodes``: mapping node name -> {``executable`` (a console script), ``params_file``
  (relative to the config root: the repository, or share/tps_lab on an install),
  ``namespace``, ``parameters`` (overrides of the params_file; nested mappings are
  flattened to dotted names; ``null`` removes a parameter of the file; an integer given
  for a double of the file stays a double),
  ``link`` (mavlink_bridge only: the sil_plant node it talks to; needed with more than one
  plant), ``per_vehicle`` (see ``vehicles``)}; started in this order; ``compose``: node names
  run in one ``tps_compose`` process (a per_vehicle template's name: all its instances);
* ``mission``: list of steps (see :data:`STEPS`); ``faults``: list of injections (see
  :data:`FAULTS`); ``record``: {``topics``: [...], ``storage``: mcap | sqlite3};
  ``report``: {``settle_time_s``, ``b_true``}; ``pass_criteria``: list of strings
  (tps_sim_bridge.sitl.criteria); ``startup_timeout_s``.

Each node gets ONE generated parameter file (``NodeSpec.write_params``): its params_file
with the overrides applied and these rules, the same for runner and launch file: every node but the clock
source (``sil_plant``) gets ``use_sim_time: true``; every ``sil_plant`` gets the scenario's
``real_time_factor``, ``mavlink.tcp_port: 0`` (no fixed port to collide on) and
``mavlink.udp_out: 127.0.0.1:<port>``, its bridge ``connection.url: udpin:127.0.0.1:<port>``
(one free UDP port per plant/bridge pair; with ``vehicles``, per vehicle, and the bridge's
``target_system`` is its vehicle's system id); a ``takeoff`` step's ``z`` becomes the bridge's
``takeoff_altitude_m``; a fault becomes the plant parameter that injects it. A scenario that
sets one of these itself is refused (it would be silently overridden otherwise).

Errors: :class:`ScenarioError`, a ValueError whose message names the file and the field,
e.g. ``mission[3].timeout_s: must be a number > 0, got 'x'``.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from tps_sim_bridge.sitl import criteria as _criteria

CLOCK_SOURCE = 'sil_plant'
BRIDGE = 'mavlink_bridge'
CONTROLLER = 'tps_controller'
COMPOSABLE = ('mocap_ingest', CONTROLLER, BRIDGE, 'sync_agent')   # tps_shell.compose
COMPOSED_NAME = 'stack'
_NAME = re.compile(r'^[A-Za-z][A-Za-z0-9_]*$')
_NS = re.compile(r'^(/[A-Za-z][A-Za-z0-9_]*)*$')
_PARAM = re.compile(r'^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*$')
TOP_KEYS = {'name', 'description', 'vehicle', 'vehicles', 'real_time_factor', 'lock_step', 'lock_step_delay_s',
            'compose', 'nodes', 'mission', 'faults',
            'record', 'report', 'pass_criteria', 'startup_timeout_s'}
NODE_KEYS = {'executable', 'params_file', 'namespace', 'parameters', 'link', 'per_vehicle'}
VEHICLE_KEYS = {'name', 'initial_position', 'initial_rpy', 'nodes', 'controller'}

# step -> {key: (kind, default)}; kind 'pos' number > 0, 'nonneg' number >= 0, 'num', 'bool'
_T = ('pos', 30.0)
STEPS = {
    'wait_heartbeat': {'timeout_s': _T},
    'wait_external_nav': {'timeout_s': _T, 'messages': ('pos', 20)},
    'arm': {'timeout_s': _T, 'idle_controller': ('bool', True)},
    'takeoff': {'timeout_s': _T, 'z': ('pos', None), 'tolerance_m': ('pos', 0.1),
                'hold_above_m': ('pos', None)},
    'hold': {'timeout_s': _T},
    'reset_estimator': {'timeout_s': _T},
    'start_trajectory': {'timeout_s': _T, 'not_before_s': ('nonneg', 0.0)},
    'fly': {'duration_s': ('pos', None), 'expect_failsafe': ('bool', False)},
    'wait': {'duration_s': ('nonneg', 0.0), 'until_s': ('nonneg', 0.0), 'timeout_s': ('pos', 120.0)},
    'land': {'timeout_s': ('pos', 60.0), 'z': ('num', 0.0), 'tolerance_m': ('pos', 0.1)},
    'disarm': {'timeout_s': ('pos', 60.0), 'auto_disarm_s': ('nonneg', 10.0)},
}
# parameters the builder sets from the scenario (a scenario may not set them itself)
RULE_KEYS = {CLOCK_SOURCE: ('real_time_factor', 'mavlink.tcp_port', 'mavlink.udp_out', 'mavlink.udp_outs',
                            'mocap.occlusions', 'lock_step.enabled', 'lock_step.delay_s', 'vehicle_names',
                            'vehicle.initial_positions', 'vehicle.initial_attitudes'),
             BRIDGE: ('connection.url', 'takeoff_altitude_m')}
# fault type -> required keys (all numbers in sim seconds except body)
FAULTS = {'mocap_dropout': ('body', 'start_s', 'duration_s')}


class ScenarioError(ValueError):
    """A bad scenario; the message names the file and the field."""


@dataclass(frozen=True)
class Step:
    kind: str
    args: dict
    vehicle: str | None = None     # one vehicle's step (scenarios with ``vehicles``); None: every one's

    def __getattr__(self, name):   # step.timeout_s etc.
        try:
            return self.__dict__['args'][name]
        except KeyError:
            raise AttributeError(name) from None


@dataclass(frozen=True)
class Fault:
    kind: str
    body: str
    start_s: float
    duration_s: float

    @property
    def end_s(self) -> float:
        return self.start_s + self.duration_s


@dataclass(frozen=True)
class NodeDecl:
    name: str
    executable: str
    params_file: str | None
    namespace: str
    parameters: dict
    link: str | None
    vehicle: str | None = None     # the vehicle a per_vehicle template was instantiated for


@dataclass
class Scenario:
    path: Path
    name: str
    description: str
    vehicle: str
    real_time_factor: float
    nodes: list
    mission: list
    faults: list
    record_topics: list
    record_storage: str
    settle_time_s: float
    b_true: list | None
    criteria: list
    startup_timeout_s: float = 60.0
    raw: dict = field(default_factory=dict, repr=False)
    lock_step: bool = False
    lock_step_delay_s: float = 0.010
    compose: tuple = ()          # node names run in one tps_compose process
    vehicles: tuple = ()         # (name, [x, y, z, roll, pitch, yaw]) per vehicle of a world scenario
    controllers: tuple = ()      # (vehicle, the vehicle whose controller flies it) where not its own

    @property
    def vehicle_names(self) -> list:
        return [v for v, _ in self.vehicles] or [self.vehicle]

    def controller_namespace(self, vehicle: str) -> str:
        """Where the tps_controller flying ``vehicle`` lives (its controller/* services)."""
        return '/' + dict(self.controllers).get(vehicle, vehicle)

    def mission_of(self, vehicle: str) -> list:
        """The steps that vehicle flies."""
        return [s for s in self.mission if s.vehicle in (None, vehicle)]


def _fail(path, where, msg):
    raise ScenarioError(f'{path}: {where}: {msg}')


def _number(path, where, v, kind):
    ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
    if kind == 'pos':
        ok = ok and v > 0
    elif kind == 'nonneg':
        ok = ok and v >= 0
    if not ok:
        need = {'pos': 'a number > 0', 'nonneg': 'a number >= 0', 'num': 'a finite number'}[kind]
        _fail(path, where, f'must be {need}, got {v!r}')
    return float(v)


def _flatten(path, where, d, prefix=''):
    out = {}
    if not isinstance(d, dict):
        _fail(path, where, f'must be a mapping, got {type(d).__name__}')
    for k, v in d.items():
        name = f'{prefix}{k}'
        if not isinstance(k, str) or not _PARAM.match(name):
            _fail(path, f'{where}.{k}', 'not a valid parameter name')
        if isinstance(v, dict):
            out.update(_flatten(path, where, v, name + '.'))
        else:
            out[name] = _param_value(path, f'{where}.{name}', v)
    return out


def _param_value(path, where, v):
    if v is None:   # an override removing a parameter of the params_file
        return None
    if isinstance(v, bool) or isinstance(v, str) or isinstance(v, int):
        return v
    if isinstance(v, float):
        if not math.isfinite(v):
            _fail(path, where, f'{v} is not finite')
        return v
    if isinstance(v, list):
        if not v:
            _fail(path, where, 'an empty list has no ROS type; leave the parameter out')
        kinds = {bool if isinstance(x, bool) else float if isinstance(x, (int, float)) else type(x)
                 for x in v}
        if len(kinds) != 1 or kinds.pop() not in (bool, float, str):
            _fail(path, where, f'a list must hold only numbers, only strings or only booleans: {v!r}')
        if all(isinstance(x, int) and not isinstance(x, bool) for x in v):
            return list(v)   # an integer array stays one
        return [float(x) if isinstance(x, (int, float)) and not isinstance(x, bool) else x for x in v]
    _fail(path, where, f'unsupported value {v!r}')


def _node(path, name, d):
    where = f'nodes.{name}'
    if not isinstance(name, str) or not _NAME.match(name):
        _fail(path, where, 'node names are letters, digits and _ (they name the log file)')
    if not isinstance(d, dict):
        _fail(path, where, 'must be a mapping with at least executable')
    extra = set(d) - NODE_KEYS
    if extra:
        _fail(path, f'{where}.{sorted(extra)[0]}', f'unknown key (known: {", ".join(sorted(NODE_KEYS))})')
    exe = d.get('executable')
    if not isinstance(exe, str) or not _NAME.match(exe):
        _fail(path, f'{where}.executable', f'must be a console script name, got {exe!r}')
    pf = d.get('params_file')
    if pf is not None and (not isinstance(pf, str) or not pf.endswith('.yaml')):
        _fail(path, f'{where}.params_file', f'must be a .yaml path, got {pf!r}')
    ns = d.get('namespace', '')
    if not isinstance(ns, str) or not _NS.match(ns):
        _fail(path, f'{where}.namespace', f"must be '' or like /uav1, got {ns!r}")
    link = d.get('link')
    if link is not None and (exe != BRIDGE or not isinstance(link, str)):
        _fail(path, f'{where}.link', f'only a {BRIDGE} node names the sil_plant node it talks to')
    params = _flatten(path, f'{where}.parameters', d.get('parameters') or {})
    per = d.get('per_vehicle', False)
    if not isinstance(per, bool):
        _fail(path, f'{where}.per_vehicle', f'must be true or false, got {per!r}')
    if per and (exe == CLOCK_SOURCE or ns):
        _fail(path, f'{where}.per_vehicle', 'a per-vehicle node is not the plant and gets /<vehicle> as its namespace')
    return NodeDecl(name, exe, pf, ns, params, link, '{vehicle}' if per else None)


def _steps(path, raw):
    if not isinstance(raw, list) or not raw:
        _fail(path, 'mission', 'must be a non-empty list of steps')
    out = []
    for i, s in enumerate(raw):
        where = f'mission[{i}]'
        if isinstance(s, str):
            s = {'step': s}
        if not isinstance(s, dict) or 'step' not in s:
            _fail(path, where, "must be a mapping with 'step'")
        kind = s['step']
        if kind not in STEPS:
            _fail(path, f'{where}.step', f'unknown step {kind!r} (known: {", ".join(STEPS)})')
        spec = STEPS[kind]
        extra = set(s) - set(spec) - {'step', 'vehicle'}
        if extra:
            _fail(path, f'{where}.{sorted(extra)[0]}', f'not a key of step {kind} '
                  f'(known: {", ".join(spec) or "none"})')
        args = {}
        for key, (kind_, default) in spec.items():
            v = s.get(key, default)
            if v is None:
                if key == 'hold_above_m':
                    continue
                _fail(path, f'{where}.{key}', f'required by step {kind}')
            if kind_ == 'bool':
                if not isinstance(v, bool):
                    _fail(path, f'{where}.{key}', f'must be true or false, got {v!r}')
                args[key] = v
            else:
                args[key] = _number(path, f'{where}.{key}', v, kind_)
        if kind == 'takeoff':
            args.setdefault('hold_above_m', args['z'] - args['tolerance_m'])
            if args['hold_above_m'] >= args['z']:
                _fail(path, f'{where}.hold_above_m', f"must be below z = {args['z']}")
        veh = s.get('vehicle')
        if veh is not None and not isinstance(veh, str):
            _fail(path, f'{where}.vehicle', f'must be a vehicle name, got {veh!r}')
        out.append(Step(kind, args, veh))
    return out


def _faults(path, raw):
    if raw is None:
        return []
    if not isinstance(raw, list):
        _fail(path, 'faults', 'must be a list')
    out = []
    for i, f in enumerate(raw):
        where = f'faults[{i}]'
        if not isinstance(f, dict) or f.get('type') not in FAULTS:
            _fail(path, f'{where}.type', f'must be one of {", ".join(FAULTS)}')
        keys = FAULTS[f['type']]
        extra = set(f) - set(keys) - {'type'}
        if extra:
            _fail(path, f'{where}.{sorted(extra)[0]}', f'not a key of {f["type"]} (known: {", ".join(keys)})')
        body = f.get('body')
        if not isinstance(body, str) or not _NAME.match(body):
            _fail(path, f'{where}.body', f'must be a mocap body name, got {body!r}')
        out.append(Fault(f['type'], body, _number(path, f'{where}.start_s', f.get('start_s'), 'pos'),
                         _number(path, f'{where}.duration_s', f.get('duration_s'), 'pos')))
    return out


def _merge(base: dict, over: dict) -> dict:
    """over on top of base: mappings merge key by key, anything else is replaced."""
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def _read(path: Path, chain=()) -> dict:
    """The file's mapping with its ``base`` (a scenario file, relative to it) merged under it."""
    if path.resolve() in chain:
        _fail(path, 'base', 'circular: ' + ' -> '.join(str(p) for p in (*chain, path.resolve())))
    try:
        raw = yaml.safe_load(path.read_text())
    except OSError as e:
        raise ScenarioError(f'{path}: cannot read: {e.strerror}') from None
    except yaml.YAMLError as e:
        raise ScenarioError(f'{path}: not valid YAML: {e}') from None
    if not isinstance(raw, dict):
        _fail(path, 'top level', 'must be a mapping')
    base = raw.pop('base', None)
    if base is None:
        return raw
    if not isinstance(base, str):
        _fail(path, 'base', f'must be a scenario file name, got {base!r}')
    parent = _read(path.parent / base, (*chain, path.resolve()))
    parent.pop('name', None)   # a derived scenario is named after its own file
    return _merge(parent, raw)


def load(path) -> Scenario:
    """Read and validate a scenario file; ScenarioError names the bad field.

    ``base: other.yaml`` (relative to this file) starts from that scenario: mappings
    (nodes, parameters, record, report) merge key by key, lists (mission, topics,
    pass_criteria, faults) are replaced whole.
    """
    path = Path(path)
    raw = _read(path)
    extra = set(raw) - TOP_KEYS
    if extra:
        _fail(path, sorted(extra)[0], f'unknown key (known: {", ".join(sorted(TOP_KEYS))})')
    name = raw.get('name', path.stem)
    if not isinstance(name, str) or not _NAME.match(name):
        _fail(path, 'name', f'must be letters, digits and _, got {name!r}')
    vehicles = _vehicles(path, raw)
    vehicle = vehicles[0][0] if vehicles else raw.get('vehicle')
    if not isinstance(vehicle, str) or not _NAME.match(vehicle):
        _fail(path, 'vehicle', f'must be a namespace name like uav1 (no /), got {vehicle!r}')
    rtf = _number(path, 'real_time_factor', raw.get('real_time_factor', 1.0), 'pos')
    nodes_raw = raw.get('nodes')
    if not isinstance(nodes_raw, dict) or not nodes_raw:
        _fail(path, 'nodes', 'must be a non-empty mapping name -> node')
    nodes = _instantiate(path, [_node(path, n, d) for n, d in nodes_raw.items()], vehicles, raw)
    mission = _steps(path, raw.get('mission'))
    faults = _faults(path, raw.get('faults'))
    rec = raw.get('record') or {}
    topics = rec.get('topics') if isinstance(rec, dict) else None
    if not isinstance(topics, list) or not topics or not all(isinstance(t, str) and t.startswith('/')
                                                             for t in topics):
        _fail(path, 'record.topics', 'must be a non-empty list of absolute topic names')
    names = [v for v, _ in vehicles] or [vehicle]
    topics = [t.replace('{vehicle}', v) for t in topics for v in (names if '{vehicle}' in t else names[:1])]
    storage = rec.get('storage', 'mcap')
    if storage not in ('mcap', 'sqlite3'):
        _fail(path, 'record.storage', f"must be 'mcap' or 'sqlite3', got {storage!r}")
    rep = raw.get('report') or {}
    if not isinstance(rep, dict) or set(rep) - {'settle_time_s', 'b_true'}:
        _fail(path, 'report', 'keys: settle_time_s, b_true')
    settle = _number(path, 'report.settle_time_s', rep.get('settle_time_s', 5.0), 'nonneg')
    b_true = rep.get('b_true')
    if b_true is not None:
        if not isinstance(b_true, list) or not b_true:
            _fail(path, 'report.b_true', 'must be a list of numbers (N)')
        b_true = [_number(path, f'report.b_true[{i}]', b, 'num') for i, b in enumerate(b_true)]
    crit_raw = raw.get('pass_criteria')
    if not isinstance(crit_raw, list) or not crit_raw:
        _fail(path, 'pass_criteria', 'must be a non-empty list (a scenario without criteria tests nothing)')
    crits = []
    for i, c in enumerate(crit_raw):
        try:
            crits.append(_criteria.parse(c))
        except ValueError as e:
            _fail(path, f'pass_criteria[{i}]', str(e))
    startup = _number(path, 'startup_timeout_s', raw.get('startup_timeout_s', 60.0), 'pos')
    lock = raw.get('lock_step', False)
    if not isinstance(lock, bool):
        _fail(path, 'lock_step', f'must be true or false, got {lock!r}')
    delay = _number(path, 'lock_step_delay_s', raw.get('lock_step_delay_s', 0.010), 'pos')
    compose = raw.get('compose', [])
    if not isinstance(compose, list) or not all(isinstance(c, str) for c in compose):
        _fail(path, 'compose', f'must be a list of node names, got {compose!r}')
    templates = {n.name[:-len(n.vehicle) - 1] for n in nodes if n.vehicle is not None}
    compose = [x for c in compose for x in ([f'{c}_{v}' for v, _ in vehicles] if c in templates else [c])]
    scn = Scenario(path, name, raw.get('description', '') or '', vehicle, rtf, nodes, mission, faults,
                   topics, storage, settle, b_true, crits, startup, raw, lock, delay, tuple(compose),
                   tuple(vehicles), _controllers(path, raw, [v for v, _ in vehicles]))
    for i, st in enumerate(mission):
        if st.vehicle is not None and st.vehicle not in scn.vehicle_names:
            _fail(path, f'mission[{i}].vehicle', f'{st.vehicle!r} is not a vehicle of this scenario')
    _check_wiring(scn)
    return scn


def _vehicles(path, raw) -> list:
    """[(name, [x, y, z, roll, pitch, yaw])] of a ``vehicles`` scenario; [] for a one-vehicle one."""
    vs = raw.get('vehicles')
    if vs is None:
        return []
    if 'vehicle' in raw:
        _fail(path, 'vehicle', "give either 'vehicle' or 'vehicles', not both")
    if not isinstance(vs, list) or len(vs) < 2:
        _fail(path, 'vehicles', 'must be a list of at least two vehicles (one: use vehicle)')
    out = []
    for i, v in enumerate(vs):
        where = f'vehicles[{i}]'
        if not isinstance(v, dict) or set(v) - VEHICLE_KEYS:
            _fail(path, where, f'a mapping with keys {", ".join(sorted(VEHICLE_KEYS))}')
        name = v.get('name')
        if not isinstance(name, str) or not _NAME.match(name) or name in [n for n, _ in out]:
            _fail(path, f'{where}.name', f'must be a new namespace name like uav2, got {name!r}')
        pos = v.get('initial_position')
        if not isinstance(pos, list) or len(pos) != 3:
            _fail(path, f'{where}.initial_position', f'must be [x, y, z] (m, ENU), got {pos!r}')
        rpy = v.get('initial_rpy', [0.0, 0.0, 0.0])
        if not isinstance(rpy, list) or len(rpy) != 3:
            _fail(path, f'{where}.initial_rpy', f'must be [roll, pitch, yaw] (rad), got {rpy!r}')
        out.append((name, [_number(path, f'{where}.initial_position', x, 'num') for x in pos]
                    + [_number(path, f'{where}.initial_rpy', x, 'num') for x in rpy]))
    return out


def _controllers(path, raw, names: list) -> tuple:
    """((vehicle, controller vehicle), ...) for the vehicles flown by another's controller."""
    out = []
    for i, v in enumerate(raw.get('vehicles') or ()):
        c = v.get('controller', v['name'])
        if c not in names:
            _fail(path, f'vehicles[{i}].controller', f'{c!r} is not a vehicle of this scenario ({names})')
        if c != v['name']:
            out.append((v['name'], c))
    return tuple(out)


def _instantiate(path, nodes: list, vehicles: list, raw: dict) -> list:
    """The per-vehicle templates, one NodeDecl per vehicle, with that vehicle's overrides."""
    templates = [n for n in nodes if n.vehicle is not None]
    if not vehicles:
        if templates:
            _fail(path, f'nodes.{templates[0].name}.per_vehicle', "needs 'vehicles'")
        return nodes
    if not templates:
        _fail(path, 'nodes', "a 'vehicles' scenario needs per_vehicle nodes (its controllers, bridges)")
    overrides = {}
    for i, v in enumerate(raw['vehicles']):
        for node, d in (v.get('nodes') or {}).items():
            if node not in [t.name for t in templates] or not isinstance(d, dict) or set(d) - {'parameters'}:
                _fail(path, f'vehicles[{i}].nodes.{node}', 'must name a per_vehicle node, with parameters only')
            overrides[(v['name'], node)] = _flatten(path, f'vehicles[{i}].nodes.{node}.parameters',
                                                    d.get('parameters') or {})
    out = []
    for n in nodes:
        if n.vehicle is None:
            out.append(n)
            continue
        for veh, _ in vehicles:
            params = {k: (v.replace('{vehicle}', veh) if isinstance(v, str) else v) for k, v in n.parameters.items()}
            params.update(overrides.get((veh, n.name), {}))
            out.append(NodeDecl(f'{n.name}_{veh}', n.executable, n.params_file, f'/{veh}', params, n.link, veh))
    return out


def _check_wiring(scn: Scenario) -> None:
    path = scn.path
    plants = [n for n in scn.nodes if n.executable == CLOCK_SOURCE]
    bridges = [n for n in scn.nodes if n.executable == BRIDGE]
    if not plants:
        _fail(path, 'nodes', f'needs a {CLOCK_SOURCE} node (the sim clock)')
    for b in bridges:
        if b.link is None and len(plants) > 1:
            _fail(path, f'nodes.{b.name}.link', f'{len(plants)} sil_plant nodes: name the one to talk to')
        if b.link is not None and b.link not in [p.name for p in plants]:
            _fail(path, f'nodes.{b.name}.link', f'{b.link!r} is not a sil_plant node')
    linked = [(b.link or plants[0].name, b.vehicle) for b in bridges]
    if len(set(linked)) != len(linked):
        _fail(path, 'nodes', 'two mavlink_bridge nodes talk to the same sil_plant vehicle')
    for b in bridges:
        if scn.vehicles and 'target_system' in b.parameters:
            _fail(path, f'nodes.{b.name}.parameters.target_system', "set by the runner in a 'vehicles' "
                  'scenario (vehicle i is system mavlink.sysid + i); remove it')
        if scn.vehicles and b.vehicle is None:
            _fail(path, f'nodes.{b.name}.per_vehicle', "a 'vehicles' scenario has a bridge per vehicle "
                  '(each vehicle its own MAVLink link): set per_vehicle: true')
    if scn.vehicles and len(plants) != 1:
        _fail(path, 'nodes', "a 'vehicles' scenario has one sil_plant: the world of all its vehicles")
    for n in scn.nodes:
        for key in RULE_KEYS.get(n.executable, ()) + ('use_sim_time',):
            if key in n.parameters:
                _fail(path, f'nodes.{n.name}.parameters.{key}', 'set by the runner from the scenario '
                      '(real_time_factor, the takeoff step, faults, the MAVLink wiring); remove it')
    by_name = {n.name: n for n in scn.nodes}
    for i, c in enumerate(scn.compose):
        if c not in by_name:
            _fail(path, f'compose[{i}]', f'{c!r} is not a node of this scenario')
        if by_name[c].executable not in COMPOSABLE:
            _fail(path, f'compose[{i}]', f'{c} ({by_name[c].executable}) is not composable '
                  f'(one of {", ".join(COMPOSABLE)})')
    if not bridges and any(s.kind in ('arm', 'takeoff', 'wait_heartbeat') for s in scn.mission):
        _fail(path, 'mission', 'arm/takeoff/wait_heartbeat need a mavlink_bridge node')
    for v in scn.vehicle_names:
        takeoffs = {s.z for s in scn.mission_of(v) if s.kind == 'takeoff'}
        if len(takeoffs) > 1:
            _fail(path, 'mission', f'takeoff steps with different z {sorted(takeoffs)}: one bridge altitude')
    fly = [i for i, s in enumerate(scn.mission) if s.kind == 'fly']
    if scn.faults and not fly:
        _fail(path, 'faults', 'a fault needs a fly step to fall into')


def config_root() -> Path:
    """Where params_file paths are relative to in a source checkout / editable install."""
    return Path(__file__).resolve().parents[2]


def read_params_file(path: Path, where: str) -> dict:
    """The flat {name: value} of a ``/**: ros__parameters:`` file (as config/ writes them)."""
    try:
        raw = yaml.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError) as e:
        raise ScenarioError(f'{where}: cannot read {path}: {e}') from None
    if not isinstance(raw, dict) or set(raw) != {'/**'} or not isinstance(raw['/**'], dict) \
            or set(raw['/**']) != {'ros__parameters'}:
        raise ScenarioError(f"{where}: {path} must hold only '/**: ros__parameters:' (as config/ does)")
    return _flatten(path, 'ros__parameters', raw['/**']['ros__parameters'] or {})


def _nest(flat: dict) -> dict:
    out = {}
    for name, v in flat.items():
        node = out
        *parents, leaf = name.split('.')
        for p in parents:
            node = node.setdefault(p, {})
        node[leaf] = v
    return out


@dataclass(frozen=True)
class NodeSpec:
    """One process: ``executable --ros-args --params-file <its file> [-r __ns:=namespace]``.

    ``parameters`` is everything the node gets: its params_file merged with the scenario's
    overrides (null removes one) and the runner's rules; :meth:`write_params` writes it as
    one ``/**: ros__parameters:`` file, the only parameter source of the process.
    """

    name: str
    executable: str
    namespace: str
    parameters: dict
    changed: tuple = ()    # names the scenario or the rules set (not the params_file's values)

    def params_yaml(self) -> str:
        return yaml.safe_dump({'/**': {'ros__parameters': _nest(self.parameters)}}, sort_keys=False)

    def write_params(self, directory) -> Path:
        path = Path(directory) / f'{self.name}.params.yaml'
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(f'# {self.name} ({self.executable}): generated by tps_sitl from the scenario\n'
                        + self.params_yaml())
        return path

    def ros_args(self, params_path) -> list:
        args = ['--params-file', str(params_path)]
        if self.namespace:
            args += ['-r', f'__ns:={self.namespace}']
        return args

    def argv(self, exe_path, params_path) -> list:
        return [str(exe_path), '--ros-args', *self.ros_args(params_path)]


@dataclass(frozen=True)
class ComposedSpec:
    """One ``tps_compose`` process holding several scenario nodes (``members``), each with
    its own parameter file and namespace; the same interface as :class:`NodeSpec`."""

    name: str
    members: tuple
    executable: str = 'tps_compose'
    namespace: str = ''

    @property
    def parameters(self) -> dict:
        return {f'{m.name}.{k}': v for m in self.members for k, v in m.parameters.items()}

    @property
    def changed(self) -> tuple:
        return tuple(f'{m.name}.{k}' for m in self.members for k in m.changed)

    def write_params(self, directory) -> list:
        return [m.write_params(directory) for m in self.members]

    def compose_args(self, params_paths) -> list:
        args = []
        for m, path in zip(self.members, params_paths):
            args += ['--node', m.executable, str(path)] + ([m.namespace] if m.namespace else [])
        return args

    def argv(self, exe_path, params_paths) -> list:
        if isinstance(params_paths, str):    # `tps_sitl check`: one placeholder for all
            params_paths = [params_paths.replace(self.name, m.name) for m in self.members]
        return [str(exe_path), *self.compose_args(params_paths)]


def build_nodes(scn: Scenario, base_dir, udp_ports: dict, speed: float | None = None,
                lock_step: bool | None = None, compose: bool | None = None) -> list:
    """The processes to start, in order: a :class:`NodeSpec` per scenario node, the nodes of
    ``compose`` in one :class:`ComposedSpec` (where the first of them stood).

    ``base_dir``: the config root params_file is relative to; ``udp_ports``: link name
    (:func:`link_names`) -> a free UDP port; ``speed`` overrides real_time_factor, ``lock_step`` the scenario's
    lock_step, ``compose`` True composes every composable node (False: none).
    """
    base_dir = Path(base_dir)
    rtf = float(speed) if speed is not None else scn.real_time_factor
    lock = scn.lock_step if lock_step is None else bool(lock_step)
    composed = (scn.compose if compose is None else
                tuple(n.name for n in scn.nodes if n.executable in COMPOSABLE) if compose else ())
    plants = plant_names(scn)
    specs = []
    for n in scn.nodes:
        where = f'{scn.path}: nodes.{n.name}.params_file'
        params = read_params_file(base_dir / n.params_file, where) if n.params_file else {}
        for k, v in n.parameters.items():
            if v is None:
                if k not in params:
                    raise ScenarioError(f'{scn.path}: nodes.{n.name}.parameters.{k}: null removes a '
                                        f'parameter of the params_file, which has no {k!r}')
                del params[k]
            elif isinstance(params.get(k), float) and isinstance(v, int) and not isinstance(v, bool):
                params[k] = float(v)   # '8' for a double of the params_file: keep it a double
            else:
                params[k] = v
        if n.executable == CLOCK_SOURCE:
            params.update({'real_time_factor': rtf, 'mavlink.tcp_port': 0})
            if scn.vehicles:
                params.update({'vehicle_names': scn.vehicle_names,
                               'vehicle.initial_positions': [float(c) for _, p in scn.vehicles for c in p[:3]],
                               'vehicle.initial_attitudes': [float(c) for _, p in scn.vehicles for c in p[3:]],
                               'mavlink.udp_outs': [f'127.0.0.1:{udp_ports[_link(n.name, v)]}'
                                                    for v in scn.vehicle_names]})
            else:
                params['mavlink.udp_out'] = f'127.0.0.1:{udp_ports[n.name]}'
            occl = [f'{f.body} {f.start_s!r} {f.end_s!r}' for f in scn.faults if f.kind == 'mocap_dropout']
            if occl:
                params['mocap.occlusions'] = occl
            if lock:
                params.update({'lock_step.enabled': True, 'lock_step.delay_s': scn.lock_step_delay_s})
        else:
            params['use_sim_time'] = True
        if n.executable == BRIDGE:
            link = _link(n.link or plants[0], n.vehicle if scn.vehicles else None)
            params['connection.url'] = f'udpin:127.0.0.1:{udp_ports[link]}'
            if scn.vehicles:        # vehicle i of the world answers as system mavlink.sysid + i
                params['target_system'] = _plant_sysid(scn, base_dir) + scn.vehicle_names.index(n.vehicle)
            takeoff = next((s.z for s in scn.mission_of(n.vehicle or scn.vehicle) if s.kind == 'takeoff'), None)
            if takeoff is not None:
                params['takeoff_altitude_m'] = takeoff
        if lock and n.executable == CONTROLLER and params.get('trigger', 'odometry') != 'odometry':
            raise ScenarioError(f"{scn.path}: nodes.{n.name}: lock_step needs trigger: odometry (the "
                                f"plant waits for the setpoint of each frame), not {params['trigger']!r}")
        from_file = read_params_file(base_dir / n.params_file, where) if n.params_file else {}
        changed = tuple(k for k in params if k not in from_file or k in n.parameters or params[k] != from_file[k]
                        or k in RULE_KEYS.get(n.executable, ()) or k == 'use_sim_time')
        specs.append(NodeSpec(n.name, n.executable, n.namespace, params, changed))
    if composed:
        members = tuple(s for s in specs if s.name in composed)
        first = specs.index(members[0])
        specs = [s for s in specs if s.name not in composed]
        specs.insert(first, ComposedSpec(COMPOSED_NAME, members))
    return specs


def plant_names(scn: Scenario) -> list:
    return [n.name for n in scn.nodes if n.executable == CLOCK_SOURCE]


def _plant_sysid(scn: Scenario, base_dir) -> int:
    plant = next(n for n in scn.nodes if n.executable == CLOCK_SOURCE)
    params = read_params_file(Path(base_dir) / plant.params_file, plant.name) if plant.params_file else {}
    return int(plant.parameters.get('mavlink.sysid', params.get('mavlink.sysid', 1)))


def _link(plant: str, vehicle: str | None) -> str:
    return plant if vehicle is None else f'{plant}.{vehicle}'


def link_names(scn: Scenario) -> list:
    """The MAVLink links a run needs a UDP port for: one per plant, or with ``vehicles`` one
    per vehicle of the world plant (``<plant>.<vehicle>``)."""
    if scn.vehicles:
        return [_link(plant_names(scn)[0], v) for v in scn.vehicle_names]
    return plant_names(scn)
