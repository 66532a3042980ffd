"""Lock-step between the SIL plant and the node chain, without ROS or sockets: the pure
bookkeeping (tps_sim_bridge.sil.lockstep) and the plant holding setpoints until capture + delay
(tps_sim_bridge.sil.plant with a link that the test feeds)."""
import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from tps_sim_bridge.autopilot.copter import GUIDED, Copter, CopterConfig
from tps_sim_bridge.autopilot.inner_loops import AttitudeRateController, ThrustMap
from tps_sim_bridge.sil.lockstep import LockStep, LockStepConfig
from tps_sim_bridge.plant.backends import make_backend
from tps_sim_bridge.plant.quadrotor import QuadrotorPlantParams
from tps_sim_bridge.sil.plant import SilPlant
from tps_sim_bridge.sil.simulated_mocap import MocapConfig, Occlusion, SimulatedMocap

CFG = LockStepConfig(delay_s=0.010, lead_s=0.050, timeout_s=0.5)


def ms(t):
    return int(math.floor(t * 1000 + 0.5))


# -- the bookkeeping ------------------------------------------------------------------------
def out(ls, *stamps):
    """Frames whose every body went out (the vehicle's sample first)."""
    for t in stamps:
        ls.sample_out(t)
        ls.published(t)


def test_free_until_the_chain_first_answers_then_bounded_by_the_oldest_frame():
    ls = LockStep(CFG)
    out(ls, 1.000, 1.005)
    assert ls.limit() == math.inf                 # nothing answered yet: the nodes are starting
    ls.navigation(1_000_000)                      # external nav of the first frame (us)
    assert ls.active and not ls.engaged
    assert ls.limit() == pytest.approx(1.005 + CFG.lead_s)
    assert ls.setpoint(ms(1.005), now=1.008) == pytest.approx(1.015)   # held until capture + delay
    assert ls.engaged and ls.limit() == math.inf  # everything published is answered
    out(ls, 1.010)
    assert ls.limit() == pytest.approx(1.020)     # engaged: capture + delay of the oldest open frame


def test_engaged_navigation_does_not_answer_a_frame_its_setpoint_is_awaited_for():
    ls = LockStep(CFG)
    out(ls, 2.000)
    ls.setpoint(ms(2.000), now=2.006)
    out(ls, 2.005)
    ls.navigation(2_005_000)                      # extnav of 2.005 arrives before its setpoint
    assert ls.limit() == pytest.approx(2.015)     # still waits for the setpoint
    assert ls.counts["nav"] == 1


def test_a_later_answer_resolves_skipped_frames_and_late_setpoints_are_counted():
    ls = LockStep(CFG)
    for k in range(4):
        out(ls, 3.0 + 0.005 * k)
    assert ls.setpoint(ms(3.010), now=3.030) == pytest.approx(3.020)   # applies at once (late)
    assert list(ls.pending) == [pytest.approx(3.015)]
    assert ls.counts["late"] == 1
    assert ls.setpoint(123456789, now=3.03) is None   # not a recent frame's tag: not a frame answer


def test_give_up_frees_the_plant_until_the_next_answer():
    ls = LockStep(CFG)
    out(ls, 4.0)
    ls.setpoint(ms(4.0), now=4.0)
    out(ls, 4.005)
    assert ls.limit() == pytest.approx(4.015)
    ls.give_up()
    assert ls.limit() == math.inf and ls.counts["timeouts"] == 1
    out(ls, 4.010)
    assert ls.limit() == math.inf                 # not active again until something answers
    ls.setpoint(ms(4.010), now=4.02)
    assert ls.active and ls.engaged


def test_an_answer_naming_a_frame_whose_other_bodies_are_still_out_counts():
    """The external nav of a frame can come back before the plant handed out the frame's
    load sample (the plant waits at its limit between the two): it still answers."""
    ls = LockStep(CFG)
    out(ls, 5.000)
    ls.navigation(5_000_000)
    ls.sample_out(5.005)                          # vehicle out, load not yet
    ls.navigation(5_005_000)
    assert ls.counts["nav"] == 2 and not ls.pending


@pytest.mark.parametrize("field, value", [("delay_s", 0.0), ("lead_s", -1.0), ("timeout_s", math.nan)])
def test_bad_configuration_is_named(field, value):
    with pytest.raises(ValueError, match=f"lock_step.{field}"):
        LockStepConfig(**{**CFG.__dict__, field: value})


# -- the plant with a lock-step ----------------------------------------------------------------
class FedLink:
    """The plant's MAVLink link, fed by the test: poll() returns what was put()."""

    def __init__(self):
        self.inbox, self.sent = [], []

    def put(self, msg):
        self.inbox.append(msg)

    def poll(self):
        out, self.inbox = self.inbox, []
        return out

    def send(self, name, fields):
        self.sent.append(name)


def flying_plant(occlusions=()):
    prm = QuadrotorPlantParams()
    backend = make_backend("model", "quadrotor", params=prm)
    cop = Copter(CopterConfig(require_external_nav=False),
                 {"MOT_THST_HOVER": prm.mass * prm.gravity / prm.thrust_max, "GUID_OPTIONS": 8})
    link = FedLink()
    plant = SilPlant.single(backend, cop, AttitudeRateController(), ThrustMap(prm.thrust_max, 0.65),
                     SimulatedMocap(MocapConfig(rate_hz=200, latency_s=0.005, occlusions=occlusions),
                                    list(backend.body_poses()), t0=backend.t),
                     link=link, physics_rate_hz=1200, autopilot_rate_hz=400,
                     weight_n=prm.mass * prm.gravity, lockstep=LockStep(CFG))
    cop.handle(mav.MAVLink_set_mode_message(1, 1, GUIDED), plant.t)
    cop.handle(mav.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0), plant.t)
    handled = []
    real = cop.handle
    cop.handle = lambda msg, t: (handled.append((round(t, 9), msg.get_type(), getattr(msg, "time_boot_ms", None))),
                                 real(msg, t))
    return plant, link, handled


def attitude_target(tag_ms):
    return mav.MAVLink_set_attitude_target_message(tag_ms, 1, 1, 128, [1, 0, 0, 0], 0.0, 0.0, 0.0, 0.5)


def run_until_frame(plant):
    """Step until a vehicle sample goes out; returns its capture stamp."""
    while True:
        samples, _ = plant.step()
        if samples:
            return samples[0].stamp


def advance(plant, until):
    """Step as sil_plant's loop does: never past lock_limit(); True if it got to ``until``."""
    while plant.t < until - 1e-9:
        if plant.t + plant.dt > plant.lock_limit() + 1e-9:
            return False
        plant.step()
    return True


def test_setpoint_applied_at_capture_plus_delay_and_the_plant_waits_for_the_next():
    plant, link, handled = flying_plant()
    t_k = run_until_frame(plant)                   # published at t_k + 5 ms
    assert plant.lock_limit() == math.inf          # the chain has not answered yet
    link.put(attitude_target(ms(t_k)))             # answered at once (a fast chain)
    assert not advance(plant, t_k + 0.050)         # ... but not the frames after it
    applied = [t for t, kind, tag in handled if kind == "SET_ATTITUDE_TARGET"]
    # held, then handled at the first autopilot tick (every 2.5 ms) at or after t_k + 10 ms
    assert len(applied) == 1
    assert t_k + CFG.delay_s - 1e-9 <= applied[0] < t_k + CFG.delay_s + 0.0025
    # engaged: stopped at capture + delay of the next frame, waiting for its setpoint
    nxt = plant.lockstep.pending[0]
    assert t_k < nxt <= t_k + 0.005 + 1e-9         # the next capture (200 Hz)
    assert plant.t <= nxt + CFG.delay_s + 1e-9 < plant.t + plant.dt
    link.put(attitude_target(ms(nxt)))             # arrives while the plant waits: on time
    plant.receive(plant.t)
    advance(plant, nxt + CFG.delay_s + 0.003)
    applied = [t for t, kind, tag in handled if kind == "SET_ATTITUDE_TARGET"]
    assert len(applied) == 2 and nxt + CFG.delay_s - 1e-9 <= applied[1] < nxt + CFG.delay_s + 0.0025
    assert plant.lockstep.counts["late"] == 0


def test_a_setpoint_after_its_due_time_is_applied_at_once_and_counted_late():
    plant, link, handled = flying_plant()
    t_k = run_until_frame(plant)
    plant.lockstep.navigation(int(round(t_k * 1e6)))    # the chain is up (extnav), not engaged
    assert advance(plant, t_k + 0.030)                  # lead_s lets the plant run on
    link.put(attitude_target(ms(t_k)))
    plant.step()
    plant.step()
    plant.step()
    applied = [t for t, kind, tag in handled if kind == "SET_ATTITUDE_TARGET"]
    assert len(applied) == 1 and applied[0] <= t_k + 0.030 + 3 * plant.dt
    assert plant.lockstep.counts["late"] == 1


def test_frames_missing_a_body_are_not_waited_for():
    plant, link, handled = flying_plant(occlusions=(Occlusion("*", 0.0, 1e9),))
    for _ in range(600):
        plant.step()
    assert plant.lockstep.counts["frames"] == 0 and plant.lock_limit() == math.inf
