"""The mission state machine and the pass criteria, driven by hand-made observations (the
real nodes fly it in test_sitl_flights.py)."""
import pytest

from tps_sim_bridge.sitl import criteria
from tps_sim_bridge.sitl.mission import FAILED, PASSED, SAFE_END_S, Mission, Observation
from tps_sim_bridge.sitl.scenario import Fault, Step


def steps(*specs):
    defaults = {'wait_heartbeat': {'timeout_s': 30.0}, 'wait_external_nav': {'timeout_s': 30.0, 'messages': 20},
                'arm': {'timeout_s': 30.0, 'idle_controller': True},
                'takeoff': {'timeout_s': 30.0, 'z': 1.0, 'tolerance_m': 0.1, 'hold_above_m': 0.3},
                'start_trajectory': {'timeout_s': 30.0, 'not_before_s': 0.0},
                'reset_estimator': {'timeout_s': 30.0},
                'fly': {'duration_s': 10.0, 'expect_failsafe': False},
                'wait': {'duration_s': 0.0, 'until_s': 0.0, 'timeout_s': 120.0},
                'land': {'timeout_s': 60.0, 'z': 0.0, 'tolerance_m': 0.1},
                'disarm': {'timeout_s': 60.0, 'auto_disarm_s': 10.0}}
    out = []
    for s in specs:
        kind, over = (s, {}) if isinstance(s, str) else s
        out.append(Step(kind, {**defaults[kind], **over}))
    return out


class World:
    """A stand-in for the nodes: answers calls, moves the altitude, keeps the time."""

    def __init__(self, mission, refuse=()):
        self.m, self.refuse = mission, set(refuse)
        self.o = Observation(t=1.0, mode=None, armed=False, altitude=0.0)
        self.calls = []
        self.failsafe = []

    def tick(self, dt=0.1, **change):
        for k, v in change.items():
            setattr(self.o, k, v)
        self.o.t += dt
        self.o.failsafe = tuple(self.failsafe)
        for name in self.m.update(self.o):
            self.calls.append(name)
            ok = name not in self.refuse
            self.m.reply(name, ok, 'ACCEPTED' if ok else 'DENIED')
            if ok and name == 'mavlink/arm':
                self.o.armed = True
            if ok and name == 'mavlink/set_mode/guided':
                self.o.mode = 'GUIDED'
            if ok and name == 'controller/land' and (self.o.altitude or 0.0) < 0.1:
                self.o.controller_status = 'IDLE output=off: landed at z=0.00'


def test_nominal_flight_calls_the_services_in_order_and_passes():
    m = Mission(steps('wait_heartbeat', 'wait_external_nav', 'arm', 'takeoff', 'start_trajectory',
                      ('fly', {'duration_s': 5.0}), 'land', 'disarm'))
    w = World(m)
    w.tick(mode='STABILIZE')
    assert m.phase == 'wait_external_nav'
    w.tick(extnav_sent=25)
    for _ in range(4):                    # arm: land (-> IDLE), guided, arm
        w.tick()
    assert w.calls == ['controller/land', 'mavlink/set_mode/guided', 'mavlink/arm', 'mavlink/takeoff']
    w.tick(altitude=0.2)
    assert 'controller/hold' not in w.calls          # below hold_above_m
    w.tick(altitude=0.5, setpoints_sent=0)
    assert w.calls[-1] == 'controller/hold'
    w.tick(altitude=0.95, setpoints_sent=5)
    assert m.phase == 'takeoff'                       # the bridge is not forwarding yet
    w.tick(altitude=0.95, setpoints_sent=20)
    assert w.calls[-1] == 'controller/start'
    w.tick()                                          # its answer came: flying
    assert m.phase == 'fly'
    t_start = m.trajectory_start_s
    while m.phase == 'fly':
        w.tick()
    assert w.o.t - t_start == pytest.approx(5.0, abs=0.11)
    assert w.calls[-1] == 'controller/land'
    w.tick(altitude=0.5)
    assert w.calls[-1] == 'controller/land'
    w.tick(altitude=0.05)
    assert w.calls[-1] == 'mavlink/land'
    w.tick(armed=False)
    w.tick()
    assert m.state == PASSED, m.log
    r = m.results()
    assert r['completed'] and r['disarmed'] and not r['failsafe_land']
    assert [s['step'] for s in r['steps']] == ['wait_heartbeat', 'wait_external_nav', 'arm', 'takeoff',
                                               'start_trajectory', 'fly', 'land', 'disarm']


def test_refused_arm_fails_naming_the_service_and_does_not_land_a_disarmed_vehicle():
    m = Mission(steps('arm', 'takeoff'))
    w = World(m, refuse={'mavlink/arm'})
    for _ in range(5):
        w.tick()
    assert m.state == FAILED
    assert m.reason == 'step arm: mavlink/arm refused: DENIED'
    assert 'mavlink/land' not in w.calls
    assert m.results()['failed_step'] == 'arm'


def test_timeout_fails_and_an_armed_vehicle_is_asked_to_land_then_waited_for():
    m = Mission(steps('arm', ('takeoff', {'timeout_s': 2.0})))
    w = World(m)
    w.tick()
    w.tick()                                   # armed, takeoff accepted, but it never climbs
    for _ in range(25):
        w.tick()
    assert 'timed out after 2 s (sim)' in m.reason and 'altitude 0.00 m' in m.reason
    assert w.calls.count('mavlink/land') == 1   # the safe end, once
    assert m.phase == 'safe_end'
    w.tick(armed=False)
    assert m.state == FAILED


def test_unexpected_failsafe_fails_and_leaves_the_landing_to_the_autopilot():
    m = Mission(steps('arm', 'start_trajectory', ('fly', {'duration_s': 10.0}), 'land'))
    w = World(m)
    for _ in range(7):
        w.tick()
    assert m.phase == 'fly'
    w.failsafe.append('flight: ACTIVE -> LAND (mocap tracking lost) -> command LAND')
    w.tick()
    assert m.phase == 'safe_end'
    assert 'failsafe during fly' in m.reason and 'mocap tracking lost' in m.reason
    n = len(w.calls)
    w.tick()
    assert w.calls[n:] == [] and 'mavlink/land' not in w.calls   # the autopilot lands on its own
    w.tick(armed=False)
    assert m.state == FAILED and m.results()['failsafe_land']


def test_expected_failsafe_passes_the_fly_step_and_a_missing_one_fails_it():
    m = Mission(steps('start_trajectory', ('fly', {'duration_s': 10.0, 'expect_failsafe': True}), 'disarm'),
                faults=[Fault('mocap_dropout', 'uav1', 3.0, 1.0)])
    w = World(m)
    w.o.armed = True
    for _ in range(30):
        w.tick()
    w.failsafe.append('flight: SETPOINT_STALE -> LAND (mocap tracking lost) -> command LAND')
    w.tick()
    t_land = w.o.t
    assert m.phase == 'disarm'
    w.tick(armed=False)
    assert m.state == PASSED, m.log
    assert m.results()['failsafe_land_t_s'] == pytest.approx(t_land)

    m = Mission(steps('start_trajectory', ('fly', {'duration_s': 2.0, 'expect_failsafe': True})))
    w = World(m)
    w.o.armed = True
    for _ in range(30):
        w.tick()
    assert m.reason.startswith('step fly no failsafe came after 2 s (sim)')


def test_fault_outside_the_fly_step_fails_the_mission():
    m = Mission(steps(('start_trajectory', {'not_before_s': 5.0}), 'fly'),
                faults=[Fault('mocap_dropout', 'uav1', 3.0, 1.0)])
    w = World(m)
    for _ in range(40):
        w.tick()
    assert m.state == FAILED
    assert "fell in step 'start_trajectory', not in 'fly'" in m.reason


def test_start_trajectory_waits_for_its_sim_time_and_disarm_asks_after_auto_disarm_s():
    m = Mission(steps(('start_trajectory', {'not_before_s': 3.0}), ('disarm', {'auto_disarm_s': 2.0})))
    w = World(m)
    w.o.armed = True
    while 'controller/start' not in w.calls:
        w.tick()
    assert w.o.t >= 3.0 and w.o.t < 3.15
    while m.phase != 'disarm':
        w.tick()
    t0 = w.o.t
    while 'mavlink/disarm' not in w.calls:
        w.tick()
    assert w.o.t - t0 == pytest.approx(2.0, abs=0.11)
    w.o.armed = False
    w.tick()
    assert m.state == PASSED


def test_wait_until_a_sim_time_then_fly():
    """A vehicle flown by another's controller: its fly window starts at the other's
    start_trajectory time (wait until_s), not when its own take-off ended; a wait that cannot
    reach its time within timeout_s fails."""
    m = Mission(steps(('wait', {'until_s': 3.0}), ('fly', {'duration_s': 2.0})))
    w = World(m)
    while m.phase != 'fly':
        w.tick()
    assert 3.0 <= w.o.t < 3.15
    t0 = w.o.t
    while m.state != PASSED:
        w.tick()
    assert w.o.t - t0 == pytest.approx(2.0, abs=0.11)
    m = Mission(steps(('wait', {'until_s': 50.0, 'timeout_s': 1.0})))
    w = World(m)
    for _ in range(15):
        w.tick()
    assert m.state == FAILED and 'wait' in m.reason


def test_safe_end_gives_up_after_its_limit():
    m = Mission(steps(('arm', {'timeout_s': 1.0})))
    w = World(m, refuse={'mavlink/set_mode/guided'})
    w.o.armed = True     # armed but GUIDED refused
    for _ in range(4):
        w.tick()
    assert m.phase == 'safe_end' and w.calls[-1] == 'mavlink/land'
    w.tick(dt=SAFE_END_S + 1)
    assert m.state == FAILED and 'still armed' in m.reason


METRICS = {'vehicles': {'/uav1': {'tracking_error': {'rms_m': 0.012, 'max_m': None, 'per': [0.1, 0.2]}}},
           'mission': {'completed': True},
           'events': [{'t': 3.5, 'topic': '/uav1/mavlink/failsafe', 'text': 'flight: ACTIVE -> LAND (mocap x)'}]}


@pytest.mark.parametrize('text,passed,why', [
    ('vehicles./uav1.tracking_error.rms_m < 0.05', True, '= 0.012'),
    ('vehicles./uav1.tracking_error.rms_m >= 0.05', False, '= 0.012'),
    ('vehicles./uav1.tracking_error.per.1 == 0.2', True, '= 0.2'),
    ('vehicles./uav1.tracking_error.max_m < 1', False, 'is null'),
    ('vehicles./uav2.tracking_error.rms_m < 1', False, "vehicles has no '/uav2' (has: /uav1)"),
    ('vehicles./uav1.tracking_error.per.5 < 1', False, "has no item '5'"),
    ('mission.completed == true', True, '= True'),
    ('mission.completed != true', False, '= True'),
    ('mission.completed < 1', False, 'is not a number'),
    ('event ~ -> LAND (mocap', True, 'first at 3.50 s on /uav1/mavlink/failsafe'),
    ('event ~ BRAKE', False, '0 event(s)'),
])
def test_criteria(text, passed, why):
    o = criteria.evaluate(criteria.parse(text), METRICS)
    assert o.passed is passed
    assert why in o.message


@pytest.mark.parametrize('bad', ['x <', 'a.b << 1', 'a.b < nan', 'a.b > true', 3.0])
def test_bad_criteria_are_refused(bad):
    with pytest.raises(ValueError):
        criteria.parse(bad)


def test_a_refused_controller_call_is_retried_then_fails():
    m = Mission(steps('start_trajectory', 'fly'))

    class Flaky(World):
        refusals = 2

        def tick(self, dt=0.1, **change):
            self.refuse = {'controller/start'} if self.refusals > 0 else set()
            n = len(self.calls)
            super().tick(dt, **change)
            if len(self.calls) > n and self.refuse:
                self.refusals -= 1
    w = Flaky(m)
    w.o.armed = True
    for _ in range(20):
        w.tick()
    assert w.calls.count('controller/start') == 3 and m.phase == 'fly', m.log
    m = Mission(steps('start_trajectory', 'fly'))
    w = World(m, refuse={'controller/start'})
    w.o.armed = True
    for _ in range(40):
        w.tick()
    assert w.calls.count('controller/start') == 4      # the first call and 3 retries
    assert m.reason == 'step start_trajectory: controller/start refused: DENIED'


def test_arm_proceeds_when_the_controller_withholds_on_a_slack_cable():
    m = Mission(steps('arm'))
    w = World(m, refuse={'controller/land'})
    orig = m.reply
    m.reply = lambda name, ok, msg: orig(name, ok, 'cannot land: controller error: cable constraint violated'
                                         if not ok else msg)
    w.o.controller_status = 'HOLD output=off: output withheld: controller error: cable constraint violated'
    for _ in range(5):
        w.tick()
    assert w.calls == ['controller/land', 'mavlink/set_mode/guided', 'mavlink/arm']
    w.tick()
    assert m.state == PASSED


def test_reset_estimator_step_calls_the_controller_service_once():
    m = Mission(steps('reset_estimator', 'start_trajectory'))
    w = World(m)
    for _ in range(4):
        w.tick()
    assert w.calls[:2] == ['controller/reset_estimator', 'controller/start']
    w2 = World(Mission(steps('reset_estimator')), refuse={'controller/reset_estimator'})
    for _ in range(12):  # refused controller calls are retried 3 times, then the step fails
        w2.tick(dt=0.5)
    assert w2.m.state == FAILED and 'controller/reset_estimator' in w2.m.reason
