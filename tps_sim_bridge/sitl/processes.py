"""Start, watch and stop the SITL node processes (no rclpy).

Each node is a console script run as its own process in its own session (so a terminal's
Ctrl-C reaches only the runner, which then stops the nodes in order), with stdout and stderr
to ``<log_dir>/<name>.log``, and a parent-death signal (SIGTERM) so no node outlives a
runner that was killed outright. Every process gets the ROS isolation of the run:
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and the run's ``ROS_DOMAIN_ID``; settings that
would widen discovery (static peers, discovery server, profile files) are removed.

``stop_all`` stops in reverse start order: SIGINT, then SIGTERM, then SIGKILL, each after a
grace period, to the child's process group (signalled only while the child is not
reaped, so the id is still its own).
"""
from __future__ import annotations

import ctypes
import os
import random
import shutil
import signal
import socket
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

FOREIGN = ('ROS_STATIC_PEERS', 'ROS_DISCOVERY_SERVER', 'ROS_LOCALHOST_ONLY',
           'FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')
PR_SET_PDEATHSIG = 1


def find_executable(name: str) -> str:
    """The console script next to this interpreter (the venv's bin/), else on PATH."""
    here = Path(sys.executable).parent / name
    if here.is_file():
        return str(here)
    found = shutil.which(name)
    if found is None:
        raise FileNotFoundError(f'console script {name!r} is neither in {here.parent} nor on PATH '
                                '(pip install -e . installs them)')
    return found


def _domain_in_use(domain: int) -> bool:
    """True if a DDS participant seems to live on ``domain`` on this host: the metatraffic
    unicast port of participant 0 (7410 + 250 d, the RTPS default port mapping) is bound."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        s.bind(('0.0.0.0', 7410 + 250 * domain))
        return False
    except OSError:
        return True
    finally:
        s.close()


def free_domain_id(low: int = 100, high: int = 232, rng=None) -> int:
    """A ROS_DOMAIN_ID in [low, high] with no participant on this host (random order)."""
    ids = list(range(low, high + 1))
    (rng or random.Random()).shuffle(ids)
    for d in ids:
        if not _domain_in_use(d):
            return d
    raise RuntimeError(f'every ROS_DOMAIN_ID in {low}..{high} is in use on this host')


def free_udp_port() -> int:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(('127.0.0.1', 0))
    port = s.getsockname()[1]
    s.close()
    return port


def ros_env(domain_id: int, base: dict | None = None, home: Path | None = None) -> dict:
    """The environment of every node of the run."""
    env = {k: v for k, v in (os.environ if base is None else base).items() if k not in FOREIGN}
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['ROS_DOMAIN_ID'] = str(int(domain_id))
    env['PYTHONUNBUFFERED'] = '1'
    env['RCUTILS_COLORIZED_OUTPUT'] = '0'
    if home is not None and 'ROS_HOME' not in env:
        h = env.get('HOME')
        if not h or not os.access(h, os.W_OK):
            env['ROS_HOME'] = str(home)
    return env


def _pdeathsig():
    try:
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    except (OSError, AttributeError):
        pass


@dataclass
class Child:
    name: str
    argv: list
    log_path: Path
    popen: subprocess.Popen
    expected_exit: bool = False

    @property
    def pid(self) -> int:
        return self.popen.pid

    def tail(self, n: int = 20) -> str:
        try:
            lines = self.log_path.read_text(errors='replace').splitlines()
        except OSError:
            return ''
        return '\n'.join(lines[-n:])


class Supervisor:
    """The run's processes. ``start`` in order; ``dead()`` lists unexpected exits."""

    def __init__(self, log_dir: Path, env: dict):
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.env = env
        self.children: list[Child] = []

    def start(self, name: str, argv: list, cwd=None, nice: int = 0) -> Child:
        """``nice`` > 0 for observers (the recorder): on a full machine they wait, the loop not."""
        log_path = self.log_dir / f'{name}.log'

        def setup():
            _pdeathsig()
            # default SIGINT/SIGTERM in the child: a runner started in the background of a
            # script has SIGINT ignored, a child would inherit that and not stop on SIGINT
            signal.signal(signal.SIGINT, signal.SIG_DFL)
            signal.signal(signal.SIGTERM, signal.SIG_DFL)
            if nice:
                os.nice(nice)
        with open(log_path, 'w') as log:
            log.write(f"$ {' '.join(argv)}\n")
            log.flush()
            popen = subprocess.Popen(argv, env=self.env, cwd=cwd, stdin=subprocess.DEVNULL, stdout=log,
                                     stderr=subprocess.STDOUT, start_new_session=True,
                                     preexec_fn=setup)
        child = Child(name, list(argv), log_path, popen)
        self.children.append(child)
        return child

    def cpu_seconds(self) -> dict:
        """utime + stime of every running child (s), from /proc; {} where unreadable."""
        out = {}
        tick = os.sysconf('SC_CLK_TCK')
        for c in self.children:
            try:
                fields = Path(f'/proc/{c.pid}/stat').read_text().rsplit(')', 1)[1].split()
                out[c.name] = (int(fields[11]) + int(fields[12])) / tick
            except (OSError, IndexError, ValueError):
                pass
        return out

    def get(self, name: str) -> Child:
        return next(c for c in self.children if c.name == name)

    def dead(self) -> list:
        """Children that exited although nobody asked them to."""
        return [c for c in self.children if not c.expected_exit and c.popen.poll() is not None]

    def stop(self, child: Child, grace_s=(10.0, 5.0)) -> int:
        """SIGINT, then SIGTERM, then SIGKILL to the child's process group; its exit code."""
        child.expected_exit = True
        for sig, wait in ((signal.SIGINT, grace_s[0]), (signal.SIGTERM, grace_s[1]), (signal.SIGKILL, 5.0)):
            if child.popen.poll() is not None:
                break
            try:
                os.killpg(child.pid, sig)
            except ProcessLookupError:
                break
            try:
                child.popen.wait(timeout=wait)
            except subprocess.TimeoutExpired:
                with open(child.log_path, 'a') as log:
                    log.write(f'\n[tps_sitl] no exit {wait:g} s after {signal.Signals(sig).name}\n')
        child.popen.wait()
        return child.popen.returncode

    def stop_all(self, grace_s=(10.0, 5.0)) -> dict:
        """Stop every child, last started first; {name: exit code}."""
        codes = {}
        for c in reversed(self.children):
            codes[c.name] = self.stop(c, grace_s)
        return codes

    def kill_all(self) -> None:
        for c in self.children:
            c.expected_exit = True
            if c.popen.poll() is None:   # not reaped: the pid is still this child's
                try:
                    os.killpg(c.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
        for c in self.children:
            c.popen.wait()


def wait_until(pred, timeout_s: float, period_s: float = 0.05) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(period_s)
    return pred()
