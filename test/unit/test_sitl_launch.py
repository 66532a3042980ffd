"""launch/sitl.launch.py: parses, is installed to share/tps_lab/launch, and starts for every
scenario the same nodes with the same parameters as tps_sitl (there is no `launch` package
on PyPI, so generate_launch_description itself is not run here)."""
import importlib.util
import re
from pathlib import Path

import pytest

from tps_sim_bridge.sitl import scenario as sc

REPO = Path(__file__).resolve().parents[2]
LAUNCH = REPO / 'launch' / 'sitl.launch.py'
SCENARIOS = sorted((REPO / 'config' / 'scenarios').glob('*.yaml'))


def _module():
    spec = importlib.util.spec_from_file_location('sitl_launch', LAUNCH)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_launch_file_compiles_and_defers_the_launch_imports():
    compile(LAUNCH.read_text(), str(LAUNCH), 'exec')
    mod = _module()          # importable without the launch package
    assert callable(mod.generate_launch_description)
    if importlib.util.find_spec('launch_ros') is None:  # the venv: no launch packages
        with pytest.raises(ImportError):
            mod.generate_launch_description()
    else:                                                 # a full install
        assert type(mod.generate_launch_description()).__name__ == 'LaunchDescription'


def test_setup_installs_the_launch_file():
    text = (REPO / 'setup.py').read_text()
    assert re.search(r"'/launch', sorted\(glob\('launch/\*\.launch\.py'", text)


@pytest.mark.parametrize('path', SCENARIOS, ids=lambda p: p.stem)
def test_launch_nodes_equal_the_runners(tmp_path, path):
    mod = _module()
    entries = mod.node_entries(path.stem, tmp_path / 'launch', speed=1.5, udp_port=42000)
    scn = sc.load(path)
    runner = sc.build_nodes(scn, sc.config_root(), {p: 42000 + i for i, p in enumerate(sc.link_names(scn))},
                            speed=1.5)
    assert [e['executable'] for e in entries] == [s.executable for s in runner]
    assert [e.get('namespace', '') for e in entries] == [s.namespace for s in runner]
    for e, s in zip(entries, runner):
        assert e['package'] == 'tps_lab'
        (params_file,) = e['parameters']
        assert sc.read_params_file(params_file, 'launch') == s.parameters, s.name


def test_launch_composes_as_the_runner_does(tmp_path):
    mod = _module()
    name = 'slung_load_circle'
    entries = mod.node_entries(name, tmp_path / 'launch', udp_port=42000, compose=True)
    scn = sc.load(REPO / 'config' / 'scenarios' / f'{name}.yaml')
    runner = sc.build_nodes(scn, sc.config_root(), {'plant': 42000}, compose=True)
    assert [e['executable'] for e in entries] == ['sil_plant', 'tps_compose']
    (stack,) = [s for s in runner if isinstance(s, sc.ComposedSpec)]
    args = entries[1]['arguments']
    assert [args[i + 1] for i, a in enumerate(args) if a == '--node'] == \
        ['mocap_ingest', 'tps_controller', 'mavlink_bridge']
    files = [Path(args[i + 2]) for i, a in enumerate(args) if a == '--node']
    for f, m in zip(files, stack.members):
        assert sc.read_params_file(f, 'launch') == m.parameters, m.name
    assert args[args.index('tps_controller') + 2] == '/uav1'
