"""Every node refuses a bad parameter by name with exit code 2 -- cases made from the one
schema (tps_shell.catalog: each node's ParamSpec table), not written per node.

For each node: a number above its range, a string outside its choices, and a value of the
wrong type (ROS nodes: the node's config/ file with that one value changed, as a user edits
it -- a ``-p`` override would lose against the file's ``/**`` entry; bag tools:
``--name value``). The processes run concurrently: they stop while declaring parameters.
"""
import pytest
import yaml

from support.ros_helpers import REPO, Proc, Result, console_script
from tps_shell.catalog import NODES
from tps_shell.params import BOOL, DOUBLE, INT, STRING, option


def _bad_values(entry):
    """(spec, bad value, what is wrong) triples for one node."""
    specs = entry.specs()
    cases = []
    ranged = next((s for s in specs if s.kind in (DOUBLE, INT) and s.hi is not None), None)
    if ranged is not None:
        over = ranged.hi + 1 if ranged.kind == INT else ranged.hi * 2.0 + 1.0
        cases.append((ranged, over, 'above the range'))
    choice = next((s for s in specs if s.kind == STRING and s.choices), None)
    if choice is not None:
        cases.append((choice, 'no_such_choice', 'not a choice'))
    typed = next((s for s in specs if s.kind in (DOUBLE, INT) and s is not ranged), ranged)
    if typed is not None:
        cases.append((typed, 'not_a_number', 'wrong type'))
    return cases


CASES = [(entry, *case) for entry in NODES for case in _bad_values(entry)]
IDS = [f'{e.executable}-{spec.name}-{why.replace(" ", "_")}' for e, spec, _, why in CASES]


def _command(console_script, tmp_path, entry, spec, value):
    exe = console_script(entry.executable)
    if entry.executable == 'bag_record':
        return [exe, '-o', tmp_path / 'bag', '/a', option(spec), str(value)]
    if entry.executable == 'bag_replay':
        return [exe, tmp_path / 'no_bag', option(spec), str(value)]
    doc = yaml.safe_load((REPO / entry.config).read_text())
    doc['/**']['ros__parameters'][spec.name] = value
    params = tmp_path / 'params.yaml'
    params.write_text(yaml.safe_dump(doc))
    return [exe, '--ros-args', '--params-file', params]


def test_every_node_has_cases():
    """The schema yields at least a range and a type case for every node of the catalog."""
    by_node = {e.executable: [why for ee, _, _, why in CASES if ee is e] for e in NODES}
    assert set(by_node) >= {'tps_controller', 'mocap_ingest', 'mavlink_bridge', 'sil_plant',
                            'tps_ping', 'bag_record', 'bag_replay'}
    for exe, whys in by_node.items():
        assert 'above the range' in whys and 'wrong type' in whys, (exe, whys)


@pytest.fixture(scope='module')
def results(tmp_path_factory, request):
    """Start every case at once; name -> (returncode, stderr)."""
    ros_env = request.getfixturevalue('ros_env_module')

    procs, results = {}, {}
    try:
        for (entry, spec, value, why), case_id in zip(CASES, IDS):
            tmp = tmp_path_factory.mktemp(case_id.replace('.', '_'))
            procs[case_id] = Proc(_command(console_script, tmp, entry, spec, value), env=ros_env)
        for case_id, p in procs.items():
            try:
                results[case_id] = p.wait(60)
            except AssertionError as err:          # still running: it accepted the value
                results[case_id] = Result(None, '', str(err))
    finally:
        for p in procs.values():
            p.kill()
    return results


@pytest.mark.ros
@pytest.mark.parametrize('case_id,entry,spec,value', [(i, e, s, v) for i, (e, s, v, _) in zip(IDS, CASES)],
                         ids=IDS)
def test_bad_parameter_exits_2_naming_it(results, case_id, entry, spec, value):
    r = results[case_id]
    named = f"'{spec.name}'" in r.stderr or option(spec) in r.stderr
    assert r.returncode == 2 and named, (entry.executable, spec.name, value, r.returncode, r.stderr[-800:])


def test_bool_options_are_flags():
    """A BOOL option takes no value (its bad-value case would be meaningless): none above."""
    assert all(spec.kind != BOOL for _, spec, _, _ in CASES)
