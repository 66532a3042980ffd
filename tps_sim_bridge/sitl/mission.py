"""The SITL mission as a state machine on sim time (no rclpy).

The runner feeds :meth:`Mission.update` an :class:`Observation` (sim time from /clock, the
bridge's latched mode/armed topics, its /diagnostics counters, the vehicle's altitude
(the bridge's mavlink/odom), the failsafe transitions it published) and makes the service calls it returns
(``std_srvs/Trigger``, names relative to the vehicle namespace); each answer goes back
through :meth:`Mission.reply`. One call is outstanding at a time.

Steps (scenario ``mission``, each with a ``timeout_s`` in sim seconds unless it has a
duration):

* ``wait_heartbeat``: the bridge published the autopilot's mode (a HEARTBEAT came);
* ``wait_external_nav``: the bridge sent ``messages`` external-nav messages;
* ``arm``: with ``idle_controller`` (default) first ``controller/land`` until the controller
  reports ``output=off`` (IDLE, or withholding: a load controller does so on a slack cable).
  On the ground it held where it first saw the vehicle, and those ground-hold setpoints,
  once forwarded, would start ArduCopter's motors and clear the landed state NAV_TAKEOFF
  needs. Then ``mavlink/set_mode/guided``, ``mavlink/arm``; done when the bridge reports
  armed;
* ``takeoff``: ``mavlink/takeoff`` (the bridge's ``takeoff_altitude_m`` = ``z``); above
  ``hold_above_m`` (default ``z - tolerance_m``) ``controller/hold``: from then on the
  controller flies; done at ``z - tolerance_m`` once the bridge forwards setpoints (it
  withholds them while ArduPilot's take-off climbs);
* ``hold``: ``controller/hold``; ``reset_estimator``: ``controller/reset_estimator``;  ``start_trajectory``: ``controller/start`` at sim time
  ``not_before_s`` or later (keeps fault windows and the flight on a fixed sim-time plan);
* ``fly``: ``duration_s`` of sim time; with ``expect_failsafe`` it passes when the bridge's
  failsafe ladder goes to LAND (or BRAKE) within it, and fails otherwise;
* ``wait``: ``duration_s``, and until sim time ``until_s`` (a vehicle flown by another's
  controller waits for the flight that vehicle's ``start_trajectory`` starts; at most
  ``timeout_s`` past the step's start);
* ``land``: ``controller/land``; at ``z + tolerance_m`` ``mavlink/land``; done when disarmed;
* ``disarm``: done when disarmed; after ``auto_disarm_s`` still armed: ``mavlink/disarm``.

A refused ``controller/*`` call is repeated up to CONTROLLER_RETRIES times RETRY_S apart (the
controller refuses while its input is not ok, e.g. one late odometry sample); the bridge
retries its MAVLink commands itself. Safe behaviour on failure: a refused call, a timeout, an unexpected failsafe LAND or a fault
window falling outside a ``fly`` step fails the mission with that reason; if the vehicle is
armed the mission asks for ``mavlink/land`` (unless the failsafe already landed it) and waits
up to ``SAFE_END_S`` for the disarm before finishing.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

RUNNING, PASSED, FAILED = 'running', 'passed', 'failed'
SAFE_END_S = 60.0
CONTROLLER_RETRIES, RETRY_S = 3, 0.5   # a refused controller/* call is repeated this often, this far apart
_FAILSAFE_LAND = re.compile(r'-> (LAND|BRAKE) \(')


@dataclass
class Observation:
    t: float                            # sim time (s)
    mode: str | None = None             # autopilot mode (bridge, latched)
    armed: bool | None = None
    extnav_sent: int = 0                # bridge diagnostics counters
    setpoints_sent: int = 0
    altitude: float | None = None       # vehicle z, world ENU (m), the autopilot's estimate
    failsafe: tuple = ()                # every failsafe transition text so far, in order
    controller_status: str = ''         # tps_controller's controller/status (latched)


class _Run:
    """One step in progress: a small sequence of stages."""

    def __init__(self, step, t0):
        self.s, self.t0, self.stage, self.pending, self.error = step, t0, 0, None, None
        self.mark = None
        self.retries, self.retry_at = CONTROLLER_RETRIES, None

    def call(self, name):
        self.pending = name
        return [name]

    def reply(self, name, ok, message, t):
        self.pending = None
        if name == 'controller/land' and self.s.kind == 'arm' and not ok:
            if 'IDLE' in message:        # "not flying (IDLE): nothing to land": idle already
                ok = True
            elif message.startswith('cannot land'):
                ok = True                # its input is not ok: it withholds (output=off)
        if ok:
            self.stage += 1
        elif name.startswith('controller/') and self.retries > 0:
            self.retries -= 1            # e.g. one stale odometry sample at that instant
            self.retry_at = t + RETRY_S
        else:
            self.error = f'{name} refused: {message}'

    def status(self, obs):
        alt = 'none' if obs.altitude is None else f'{obs.altitude:.2f} m'
        return f'stage {self.stage}, altitude {alt}, armed {obs.armed}, mode {obs.mode}'


def _poll(run: _Run, obs: Observation, new_land: bool):
    """(calls, done) for the step in progress; new_land: a failsafe LAND just came."""
    s, k = run.s, run.s.kind
    el = obs.t - run.t0
    if k == 'wait_heartbeat':
        return [], obs.mode is not None
    if k == 'wait_external_nav':
        return [], obs.extnav_sent >= s.messages
    if k == 'arm':
        if run.stage == 0:
            if not s.idle_controller:
                run.stage = 2
            else:
                return run.call('controller/land'), False
        if run.stage == 1:   # IDLE: no setpoints until controller/hold in the take-off
            if ' output=off' in obs.controller_status:
                run.stage = 2
            else:
                return [], False
        if run.stage == 2:
            return run.call('mavlink/set_mode/guided'), False
        if run.stage == 3:
            return run.call('mavlink/arm'), False
        # and the bridge has seen the armed HEARTBEAT: a take-off requested before that is not
        # protected by its take-off hold (it would forward setpoints at once)
        return [], obs.armed is True
    if k == 'takeoff':
        if run.stage == 0:
            return run.call('mavlink/takeoff'), False
        if run.stage == 1:
            if obs.altitude is not None and obs.altitude >= s.hold_above_m:
                return run.call('controller/hold'), False
            return [], False
        if run.mark is None:
            run.mark = obs.setpoints_sent
        return [], (obs.altitude is not None and obs.altitude >= s.z - s.tolerance_m
                    and obs.setpoints_sent > run.mark + 10)
    if k == 'hold':
        return (run.call('controller/hold'), False) if run.stage == 0 else ([], True)
    if k == 'reset_estimator':
        return (run.call('controller/reset_estimator'), False) if run.stage == 0 else ([], True)
    if k == 'start_trajectory':
        if run.stage == 0:
            return (run.call('controller/start'), False) if obs.t >= s.not_before_s else ([], False)
        return [], True
    if k == 'fly':
        if s.expect_failsafe:
            return [], new_land
        return [], el >= s.duration_s
    if k == 'wait':
        return [], el >= s.duration_s and obs.t >= s.until_s
    if k == 'land':
        if run.stage == 0:
            return run.call('controller/land'), False
        if run.stage == 1:
            if obs.altitude is not None and obs.altitude <= s.z + s.tolerance_m:
                return run.call('mavlink/land'), False
            return [], False
        return [], obs.armed is False
    if k == 'disarm':
        if obs.armed is False:
            return [], True
        if run.stage == 0 and el >= s.auto_disarm_s:
            return run.call('mavlink/disarm'), False
        return [], False
    raise AssertionError(f'unknown step {k}')


def _limit(step):
    if step.kind == 'fly':
        return step.duration_s
    if step.kind == 'wait':
        return step.duration_s + step.timeout_s
    return step.timeout_s


@dataclass
class Mission:
    steps: list
    faults: list = field(default_factory=list)
    state: str = RUNNING
    reason: str = ''
    log: list = field(default_factory=list)         # (sim t, text)
    spans: list = field(default_factory=list)       # per finished step {step, start_s, end_s}
    i: int = 0
    _run: _Run | None = None
    _failsafe_seen: int = 0
    _failsafe_land: list = field(default_factory=list)
    _faults_checked: set = field(default_factory=set)
    _safe_end_t: float | None = None
    _land_asked: bool = False
    trajectory_start_s: float | None = None
    last: Observation | None = None
    max_altitude: float = -math.inf

    @property
    def phase(self) -> str:
        if self._safe_end_t is not None and self.state == RUNNING:
            return 'safe_end'
        if self.state != RUNNING:
            return self.state
        return self.steps[self.i].kind if self.i < len(self.steps) else 'done'

    @property
    def finished(self) -> bool:
        return self.state != RUNNING

    def _note(self, t, text):
        self.log.append((t, text))

    def _fail(self, obs, reason):
        if self._safe_end_t is not None:
            return
        self.reason = reason
        self._note(obs.t, f'FAILED: {reason}')
        self._safe_end_t = obs.t

    def update(self, obs: Observation) -> list:
        """Advance on a new observation; returns the service calls to make now."""
        self.last = obs
        if obs.altitude is not None:
            self.max_altitude = max(self.max_altitude, obs.altitude)
        if self.state != RUNNING:
            return []
        new = list(obs.failsafe[self._failsafe_seen:])
        self._failsafe_seen = len(obs.failsafe)
        new_land = False
        for text in new:
            self._note(obs.t, f'failsafe {text}')
            if _FAILSAFE_LAND.search(text):
                self._failsafe_land.append((obs.t, text))
                new_land = True
        if self._safe_end_t is not None:
            return self._safe_end(obs)
        step = self.steps[self.i] if self.i < len(self.steps) else None
        for j, f in enumerate(self.faults):
            if j not in self._faults_checked and obs.t >= f.start_s:
                self._faults_checked.add(j)
                where = step.kind if step is not None else 'after the mission'
                self._note(obs.t, f'fault {f.kind} {f.body} [{f.start_s}, {f.end_s}] s begins in {where}')
                if where != 'fly':
                    self._fail(obs, f'fault {f.kind} at sim t={f.start_s} s fell in step {where!r}, not in '
                               "'fly': start the trajectory earlier (start_trajectory.not_before_s) or the "
                               'fault later')
                    return self._safe_end(obs)
        if new_land and not (step is not None and step.kind == 'fly' and step.expect_failsafe):
            self._fail(obs, f"failsafe during {step.kind if step else 'the end'}: {self._failsafe_land[-1][1]}")
            return self._safe_end(obs)
        if step is None:
            return self._finish(obs, PASSED, '')
        if self._run is None:
            self._run = _Run(step, obs.t)
            self._note(obs.t, f'step {self.i} {step.kind} begins')
        run = self._run
        if run.error:
            self._fail(obs, f'step {step.kind}: {run.error}')
            return self._safe_end(obs)
        if run.pending or (run.retry_at is not None and obs.t < run.retry_at):
            return []
        calls, done = _poll(run, obs, new_land)
        if not done and obs.t - run.t0 > _limit(step):
            what = 'no failsafe came' if step.kind == 'fly' else 'timed out'
            run.pending = None
            self._fail(obs, f'step {step.kind} {what} after {_limit(step):g} s (sim): {run.status(obs)}')
            return self._safe_end(obs)
        if done:
            self.spans.append({'step': step.kind, 'start_s': run.t0, 'end_s': obs.t})
            self._note(obs.t, f'step {self.i} {step.kind} done')
            if step.kind == 'start_trajectory':
                self.trajectory_start_s = obs.t
            self.i += 1
            self._run = None
            if self.i == len(self.steps):
                return self._finish(obs, PASSED, '')
            return self.update(obs)
        return calls

    def reply(self, service: str, success: bool, message: str) -> None:
        """The answer to a call update() returned."""
        t = self.last.t if self.last else math.nan
        self._note(t, f'{service}: success={success} {message}')
        if self._run is not None and self._run.pending == service:
            self._run.reply(service, success, message, t)

    def _safe_end(self, obs):
        if obs.armed is False:
            return self._finish(obs, FAILED, self.reason)
        if obs.t - self._safe_end_t > SAFE_END_S:
            return self._finish(obs, FAILED, self.reason + f'; still armed {SAFE_END_S:g} s later')
        if not self._failsafe_land and not self._land_asked:
            self._land_asked = True
            self._note(obs.t, 'safe end: asking the autopilot to LAND')
            return ['mavlink/land']
        return []

    def _finish(self, obs, state, reason):
        self.state, self.reason = state, reason
        self._note(obs.t, f'mission {state}' + (f': {reason}' if reason else ''))
        return []

    def abort(self, t: float, reason: str) -> None:
        """Stop now (node died, Ctrl-C): FAILED with that reason, no safe end."""
        if self.state == RUNNING:
            self.state, self.reason = FAILED, reason
            self._note(t, f'mission aborted: {reason}')

    def results(self) -> dict:
        """The ``mission.*`` metrics of the pass criteria."""
        o = self.last
        return {'completed': self.state == PASSED, 'state': self.state, 'reason': self.reason,
                'failed_step': (self.steps[self.i].kind if self.state == FAILED and self.i < len(self.steps)
                                else None),
                'failsafe_land': bool(self._failsafe_land),
                'failsafe_land_t_s': self._failsafe_land[0][0] if self._failsafe_land else None,
                'failsafe_events': [t for _, t in self.log if t.startswith('failsafe ')],
                'disarmed': bool(o is not None and o.armed is False),
                'final_altitude_m': None if o is None else o.altitude,
                'max_altitude_m': None if not math.isfinite(self.max_altitude) else self.max_altitude,
                'trajectory_start_s': self.trajectory_start_s,
                'sim_time_s': None if o is None else o.t,
                'steps': list(self.spans),
                'log': [f'{t:.3f} {text}' for t, text in self.log]}
