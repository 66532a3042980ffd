"""Helpers for tests that start ROS 2 processes (no ROS import here: plain subprocesses)."""

import os
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
PING_YAML = REPO / 'config' / 'ping.yaml'


def console_script(name: str) -> Path:
    """The console script ``name`` next to this interpreter (the venv's bin/)."""
    path = Path(sys.executable).parent / name   # not resolved: a venv python is a symlink
    if not path.is_file():
        raise FileNotFoundError(f'console script {name!r} not in {path.parent}; '
                                'run `make venv` (pip install -e .)')
    return path


@dataclass
class Result:
    returncode: int
    stdout: str
    stderr: str


class Proc:
    """A subprocess whose output goes to temporary files (no pipe can fill up and block)."""

    def __init__(self, cmd, env, cwd=None):
        self._out = tempfile.TemporaryFile(mode='w+')
        self._err = tempfile.TemporaryFile(mode='w+')
        self.cmd = [str(c) for c in cmd]
        self.popen = subprocess.Popen(self.cmd, env=env, cwd=cwd, stdin=subprocess.DEVNULL,
                                      stdout=self._out, stderr=self._err, text=True)

    def _read(self) -> Result:
        self._out.seek(0)
        self._err.seek(0)
        return Result(self.popen.returncode, self._out.read(), self._err.read())

    def output_so_far(self) -> str:
        """stdout + stderr written so far (the process may still be running)."""
        return ''.join(os.pread(f.fileno(), 1 << 22, 0).decode(errors='replace')
                       for f in (self._out, self._err))

    def wait_for_text(self, text: str, timeout: float) -> bool:
        """Poll the output until ``text`` appears; False on timeout or exit."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if text in self.output_so_far():
                return True
            if self.popen.poll() is not None:
                return text in self.output_so_far()
            time.sleep(0.05)
        return False

    def wait(self, timeout: float) -> Result:
        """Wait for exit; on timeout kill it and raise (with its output in the message)."""
        try:
            self.popen.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.popen.kill()
            self.popen.wait()
            r = self._read()
            raise AssertionError(f'{self.cmd} did not exit within {timeout} s\n'
                                 f'stdout:\n{r.stdout}\nstderr:\n{r.stderr}') from None
        return self._read()

    def stop(self, sig=signal.SIGTERM, timeout: float = 10.0) -> Result:
        """Send ``sig`` (if still running) and wait for the exit."""
        if self.popen.poll() is None:
            self.popen.send_signal(sig)
        return self.wait(timeout)

    def kill(self):
        if self.popen.poll() is None:
            self.popen.kill()
            self.popen.wait()


def ping_cmd(exe, role=None, ns='/uav1', params_file=PING_YAML, params=()):
    """``tps_ping --ros-args --params-file FILE -r __ns:=NS [-p role:=ROLE] [-p k:=v ...]``."""
    cmd = [str(exe), '--ros-args', '--params-file', str(params_file), '-r', f'__ns:={ns}']
    if role is not None:
        cmd += ['-p', f'role:={role}']
    for p in params:
        cmd += ['-p', p]
    return cmd


def summary_line(text: str) -> str:
    """The last ``tps_ping summary:`` line printed on stdout."""
    lines = [ln for ln in text.splitlines() if ln.startswith('tps_ping summary:')]
    if not lines:
        raise AssertionError(f'no summary line in:\n{text}')
    return lines[-1]
