"""The world kind ``manipulator`` (thesis 2.6) on both engines: a rigid bar on a ball joint at the
vehicle's centre of mass with an end mass. The bar keeps its length; its torque turns the bar,
not the pair's centre of mass (and, with reaction "vehicle", the pair keeps its angular
momentum; with "none" the vehicle's own is untouched); the translational part is the thesis
model (2.6.7)-(2.6.11); the free swing has the two-body pendulum's frequency; a grasp keeps the
momentum, a release the end's velocity; on the ground the bar hangs free under the tall gear;
a world of one is the single backend; the SIL plant's joint input goes limp when stale and a
lock-step frame waits for both of its answers."""
import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from tps_control.geometry import exp_so3
from tps_control.manipulator import ManipulatorParams
from tps_sim_bridge.plant.backends import make_backend
from tps_sim_bridge.plant.manipulator import field_of
from tps_sim_bridge.plant.mujoco_models import LOAD_RADIUS, manipulator_gear_height
from tps_sim_bridge.plant.quadrotor import QuadrotorPlantParams, QuadrotorState
from tps_sim_bridge.plant.world import Entry, build_world

PRM = QuadrotorPlantParams()             # IRIS: 1.442 kg, RotorS inertia (armature split in MuJoCo)
M, m, L, G = PRM.mass, 0.35, 0.35, 9.81
ENGINES = ("model", "mujoco")
# MuJoCo's end mass is a small sphere (the slung load's): its rotational inertia about its centre
I_END = {"model": 0.0, "mujoco": 0.4 * m * LOAD_RADIUS ** 2}
# how closely each engine keeps a constraint / a conservation law (the model projects onto the bar;
# MuJoCo's ball joint is solved to its own tolerance)
TOL = {"model": 1e-12, "mujoco": 1e-6}


def backend(engine, state=None, **kw):
    st = state if state is not None else QuadrotorState(p=np.array((0.0, 0.0, 5.0)))
    return make_backend(engine, "manipulator", params=PRM, state=st, load_mass=m, length=L, **kw)


def tumbling():
    return QuadrotorState(p=np.array((0.0, 0.0, 5.0)), R=exp_so3(np.array((0.1, 0.2, 0.3))),
                          omega=np.array((0.3, -0.2, 0.1)))


def bar(b):
    P, p = b.vehicle().p, b.load_state()[0]
    return P, p, float(np.linalg.norm(P - p))


@pytest.mark.parametrize("engine", ENGINES)
def test_the_bar_keeps_its_length_under_any_inputs(engine):
    b = backend(engine, tumbling(), direction=(0.3, 0.2, 1.0), load_velocity=(0.5, -0.3, 0.2))
    rng = np.random.default_rng(1)
    worst_len = worst_rate = 0.0
    for k in range(1500):
        if k % 50 == 0:
            b.set_joint_torque(rng.normal(size=3) * 0.5)
            u = (rng.uniform(5.0, 25.0), rng.normal(size=3) * 0.2)
        b.step(1e-3, *u)
        P, p, length = bar(b)
        n = (P - p) / length
        worst_len = max(worst_len, abs(length - L))
        worst_rate = max(worst_rate, abs(float(n @ (b.vehicle().v - b.load_state()[1]))))
    assert worst_len < TOL[engine] * 10 and worst_rate < TOL[engine] * 100, (worst_len, worst_rate)


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("reaction", ["vehicle", "none"])
def test_the_torque_turns_the_bar_not_the_centre_of_mass(engine, reaction):
    """Free fall (no thrust, no body torque) with a constant joint torque: the pair's centre of
    mass falls ballistically, the bar turns by tens of degrees; with reaction 'vehicle' the
    vehicle takes -tau and the pair's angular momentum about its centre of mass is kept, with
    'none' the vehicle's own (R J omega) is."""
    b = backend(engine, tumbling(), direction=(0.3, 0.2, 1.0), load_velocity=(0.5, 0.0, 0.0), reaction=reaction)
    c0, w0 = b.center_of_mass()
    H0, n0 = b.angular_momentum(), b.direction()
    s0 = b.vehicle()
    spin0 = s0.R @ PRM.inertia @ s0.omega
    b.set_joint_torque((0.3, -0.2, 0.4))
    for _ in range(1000):
        b.step(1e-3, 0.0, np.zeros(3))
    t = 1.0
    c, _ = b.center_of_mass()
    assert np.linalg.norm(c - (c0 + w0 * t - 0.5 * G * t * t * np.array((0.0, 0.0, 1.0)))) < TOL[engine] * 10
    assert math.degrees(math.acos(float(b.direction() @ n0))) > 30.0
    s = b.vehicle()
    spin = s.R @ PRM.inertia @ s.omega
    if reaction == "vehicle":
        assert np.linalg.norm(b.angular_momentum() - H0) < TOL[engine] * 100
        assert np.linalg.norm(spin - spin0) > 0.1        # the vehicle took the reaction
    else:
        assert np.linalg.norm(spin - spin0) < TOL[engine] * 100
        assert np.linalg.norm(b.angular_momentum() - H0) > 0.1   # an external torque on the pair


def test_the_translation_is_the_thesis_model_2_6_7():
    """The model backend's accelerations of P and p equal field_of (2.6.8)-(2.6.9) with U + b = T
    and r = R e3 (tau the joint torque across the bar), at random states."""
    rng = np.random.default_rng(3)
    prm = ManipulatorParams(M, m, L)
    for _ in range(20):
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        st = QuadrotorState(p=np.array((0.0, 0.0, 5.0)), v=rng.normal(size=3), R=exp_so3(rng.normal(size=3)))
        w = np.cross(n, rng.normal(size=3))
        b = backend("model", st, direction=n, load_velocity=st.v - L * np.cross(w, n))
        tau = rng.normal(size=3)
        b.set_joint_torque(tau)
        T = rng.uniform(5.0, 25.0)
        y = np.concatenate((b.p, b.v, b.P, b.V, b.R[:, 2]))
        f = field_of(prm, y, T, np.zeros(3), tau - float(tau @ n) * n)
        h = 1e-6
        b.step(h, T, np.zeros(3))
        assert np.allclose((b.v - y[3:6]) / h, f[3:6], atol=1e-4)
        assert np.allclose((b.V - y[9:12]) / h, f[9:12], atol=1e-4)


@pytest.mark.parametrize("engine", ENGINES)
def test_the_free_swing_has_the_two_body_pendulum_frequency(engine):
    """Hover thrust (M + m) g, no torques: the bar swings about the vehicle, which moves back and
    forth, at omega^2 = m g L / (mu L^2 + I_end), mu = M m/(M + m) (g (M + m)/(M L) for a point
    mass: Lagrange on the relative coordinate)."""
    b = backend(engine, direction=(0.0, 1e-3, 1.0))
    ts, ys = [], []
    for _ in range(10000):
        b.step(1e-3, (M + m) * G, np.zeros(3))
        ts.append(b.t)
        ys.append(b.load_state()[0][1] - b.vehicle().p[1])
    ts, ys = np.array(ts), np.array(ys)
    i = np.where((ys[:-1] < 0.0) & (ys[1:] >= 0.0))[0]
    tc = ts[i] - ys[i] * (ts[i + 1] - ts[i]) / (ys[i + 1] - ys[i])
    measured = 2 * math.pi * (len(tc) - 1) / (tc[-1] - tc[0])
    mu = M * m / (M + m)
    assert math.isclose(measured, math.sqrt(m * G * L / (mu * L * L + I_END[engine])), rel_tol=1e-4), measured


@pytest.mark.parametrize("engine", ENGINES)
def test_a_grasp_keeps_the_momentum_and_a_release_the_end_velocity(engine):
    b = backend(engine, tumbling(), direction=(0.3, 0.2, 1.0), load_velocity=(0.5, -0.3, 0.2))
    for _ in range(100):
        b.step(1e-3, 15.0, np.zeros(3))
    mom = M * b.vehicle().v + m * b.load_state()[1]
    b.set_load_mass(0.5)                     # grasp: an object of 0.15 kg at rest joins the end
    after = M * b.vehicle().v + 0.5 * b.load_state()[1]
    assert np.linalg.norm(after - mom) < TOL[engine] * 100, (after, mom)
    P, p, length = bar(b)
    assert abs(length - L) < TOL[engine] * 10
    assert abs(float((P - p) @ (b.vehicle().v - b.load_state()[1]))) < TOL[engine] * 100
    v_end = b.load_state()[1]
    b.set_load_mass(0.2)                     # release: the object leaves with the end's velocity
    assert np.linalg.norm(b.load_state()[1] - v_end) < TOL[engine] * 100
    c, _ = b.center_of_mass()
    for _ in range(500):                     # the lighter end mass flies on, the bar kept
        b.step(1e-3, 15.0, np.zeros(3))
    assert abs(bar(b)[2] - L) < TOL[engine] * 10


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("body", ["uav1", "load"])
def test_an_impulse_on_either_body_is_the_pairs_momentum_and_the_bar_passes_its_radial_part(engine, body):
    b = backend(engine, tumbling(), direction=(0.3, 0.2, 1.0), load_velocity=(0.5, -0.3, 0.2))
    mom = M * b.vehicle().v + m * b.load_state()[1]
    J = np.array((0.05, -0.02, 0.03))
    b.apply_impulse(body, J)
    after = M * b.vehicle().v + m * b.load_state()[1]
    assert np.linalg.norm(after - mom - J) < TOL[engine] * 100
    P, p, _ = bar(b)
    assert abs(float((P - p) @ (b.vehicle().v - b.load_state()[1]))) < TOL[engine] * 100


@pytest.mark.parametrize("engine", ENGINES)
def test_on_the_ground_the_bar_hangs_free_and_the_take_off_lifts_both(engine):
    """The vehicle landed, the bar hanging straight down between the legs of a gear taller than
    it (manipulator_gear_height): pushed, the end mass swings about the resting vehicle at
    sqrt(g/L) without touching the floor; a thrust above (M + m) g lifts the pair."""
    b = backend(engine, QuadrotorState(p=np.zeros(3)))
    floor = -manipulator_gear_height(L) if engine == "mujoco" else -math.inf
    for _ in range(300):                     # settle on the feet
        b.step(1e-3, 0.0, np.zeros(3))
    P0 = b.vehicle().p
    assert b.on_ground and abs(P0[2]) < 2e-3
    b.apply_impulse("load", (m * 0.05, 0.0, 0.0))      # 0.05 m/s: 1.5 deg, the period 5e-5 longer
    lowest, xs, ts = math.inf, [], []
    for k in range(4000):
        b.step(1e-3, 0.5 * M * G, np.zeros(3))          # motors spinning, not lifting
        p = b.load_state()[0]
        lowest = min(lowest, p[2] - LOAD_RADIUS)
        xs.append(p[0] - b.vehicle().p[0])
        ts.append(b.t)
    assert lowest > floor + 0.04 and np.linalg.norm(b.vehicle().p - P0) < 2e-3 and b.on_ground
    xs, ts = np.array(xs), np.array(ts)
    i = np.where((xs[:-1] < 0.0) & (xs[1:] >= 0.0))[0]
    tc = ts[i] - xs[i] * (ts[i + 1] - ts[i]) / (xs[i + 1] - xs[i])
    w = 2 * math.pi * (len(tc) - 1) / (tc[-1] - tc[0])
    I = I_END[engine]                                    # the vehicle is the fixed pivot
    # (MuJoCo's vehicle rocks a little on its soft foot contacts: the pivot is not quite fixed)
    assert math.isclose(w, math.sqrt(m * G * L / (m * L * L + I)), rel_tol=2e-4 if engine == "model" else 1e-3), w
    for _ in range(1000):
        b.step(1e-3, 1.2 * (M + m) * G, np.zeros(3))
    assert not b.on_ground and b.vehicle().p[2] > 0.3 and abs(bar(b)[2] - L) < TOL[engine] * 10


@pytest.mark.parametrize("engine", ENGINES)
def test_a_world_of_one_is_the_single_backend(engine):
    st = QuadrotorState(p=np.array((0.0, 0.0, 1.0)), R=exp_so3(np.array((0.1, 0.0, 0.2))))
    kw = dict(load_mass=m, length=L, direction=(0.2, 0.0, 1.0))
    single = make_backend(engine, "manipulator", params=PRM, state=st, **kw)
    world = build_world(engine, [Entry("manipulator", ("uav1",), PRM, (st,), kw)])
    assert world.vehicle_names == ("uav1",) and set(world.body_poses()) == {"uav1", "load"}
    assert world.slots[0].manipulator == "load"
    for k in range(400):
        u = (17.0 + math.sin(0.01 * k), np.array((0.01, -0.02, 0.005)) * math.cos(0.02 * k))
        tau = np.array((0.2, -0.1, 0.05)) * math.sin(0.03 * k)
        if k == 200:
            single.set_load_mass(0.5)
            world.slots[0].set_load_mass(0.5)
        single.set_joint_torque(tau)
        world.slots[0].set_joint_torque(tau)
        single.step(1e-3, *u)
        world.slots[0].step(1e-3, *u)
        world.advance()
    a, w = single.vehicle(), world.vehicle(0)
    assert np.array_equal(a.p, w.p) and np.array_equal(a.R, w.R)
    assert np.array_equal(single.body_poses()["load"][0], world.body_poses()["load"][0])


@pytest.mark.parametrize("engine", ENGINES)
def test_a_world_of_several_kinds_holds_a_manipulator(engine):
    entries = [Entry("quadrotor", ("uav1",), PRM, (QuadrotorState(p=np.array((0.0, 0.0, 0.0))),)),
               Entry("manipulator", ("uav2",), PRM, (QuadrotorState(p=np.array((3.0, 0.0, 0.0))),),
                     dict(load_mass=m, length=L))]
    world = build_world(engine, entries)
    assert set(world.body_poses()) == {"uav1", "uav2", "uav2_load"}
    assert world.slots[0].manipulator is None and world.slots[1].manipulator == "uav2_load"
    for _ in range(500):   # both rest (MuJoCo: one floor, under the manipulator's tall gear)
        world.step(1e-3, [0.0, 0.0], [np.zeros(3)] * 2)
    assert abs(world.vehicle(0).p[2]) < 2e-3 and abs(world.vehicle(1).p[2]) < 2e-3
    assert np.allclose(world.body_poses()["uav2_load"][0], (3.0, 0.0, -L), atol=2e-3)
    with pytest.raises((ValueError, KeyError, AttributeError)):
        world.slots[0].set_joint_torque((0.0, 0.0, 0.1))


def test_bad_arguments_are_refused_by_name():
    with pytest.raises(ValueError, match="reaction"):
        backend("model", reaction="sometimes")
    with pytest.raises(ValueError, match="manipulator is 0.35 m"):
        backend("model", load_position=(0.0, 0.0, 4.0))
    with pytest.raises(ValueError, match="load_mass"):
        backend("model").set_load_mass(0.0)
    with pytest.raises(ValueError, match="must be a free vehicle"):
        from tps_sim_bridge.plant.mujoco_backend import MujocoWorld, manipulator_spec
        st = QuadrotorState(p=np.array((0.0, 0.0, 1.0)))
        MujocoWorld([("s1", PRM, st, "ball")], manipulators=[manipulator_spec("arm", "s1", st)])


# -- the SIL plant's joint input ------------------------------------------------------------------
class FedLink:
    """The plant's MAVLink link, fed by the test."""

    def __init__(self):
        self.inbox = []

    def put(self, msg):
        self.inbox.append(msg)

    def poll(self):
        out, self.inbox = self.inbox, []
        return out

    def send(self, name, fields):
        pass


def sil_manipulator(lockstep=True):
    from tps_sim_bridge.autopilot.copter import GUIDED, Copter, CopterConfig
    from tps_sim_bridge.autopilot.inner_loops import AttitudeRateController, ThrustMap
    from tps_sim_bridge.sil.lockstep import LockStep, LockStepConfig
    from tps_sim_bridge.sil.plant import SilPlant
    from tps_sim_bridge.sil.simulated_mocap import MocapConfig, SimulatedMocap
    world = build_world("model", [Entry("manipulator", ("uav1",), PRM,
                                        (QuadrotorState(p=np.array((0.0, 0.0, 2.0))),), dict(load_mass=m, length=L))])
    cop = Copter(CopterConfig(require_external_nav=False),
                 {"MOT_THST_HOVER": (M + m) * G / PRM.thrust_max, "GUID_OPTIONS": 8})
    link = FedLink()
    from tps_sim_bridge.sil.plant import vehicle_of
    ls = LockStep(LockStepConfig(delay_s=0.010, lead_s=0.050, timeout_s=0.5)) if lockstep else None
    v = vehicle_of(world, 0, cop, AttitudeRateController(), ThrustMap(PRM.thrust_max, 0.65), link=link,
                   weight_n=M * G, lockstep=ls)
    plant = SilPlant(world, [v], SimulatedMocap(MocapConfig(rate_hz=200, latency_s=0.005), list(world.body_poses()),
                                                 t0=world.t))
    cop.handle(mav.MAVLink_set_mode_message(1, 1, GUIDED), plant.t)
    cop.handle(mav.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0), plant.t)
    return plant, link, v


def test_the_joint_torque_goes_limp_when_stale():
    plant, _, v = sil_manipulator(lockstep=False)
    for _ in range(12):
        plant.step()
    v.joint_torque(plant.t, (0.0, 0.3, 0.0), plant.t)
    for _ in range(3):
        plant.step()
    assert np.allclose(plant.world.members[0].backend.joint_torque, (0.0, 0.3, 0.0))
    while plant.t < 0.01 + 0.1 + 0.01:              # joint_timeout_s (0.1 s) after its stamp
        plant.step()
    assert np.all(plant.world.members[0].backend.joint_torque == 0.0)
    v.load_mass(0.5)
    assert plant.world.members[0].backend.m == 0.5 and v.joint_counts["mass_changes"] == 1
    with pytest.raises(ValueError, match="positive"):
        v.load_mass(-1.0)


def test_a_lock_step_frame_waits_for_its_setpoint_and_its_joint_torque():
    plant, link, v = sil_manipulator()

    def frame():
        while True:
            samples, _ = plant.step()
            if {s.body for s in samples} == {"uav1", "load"}:
                return samples[0].stamp

    def advance(until):
        while plant.t < until - 1e-9:
            if plant.t + plant.dt > plant.lock_limit() + 1e-9:
                return False
            plant.step()
        return True

    def target(t_k):
        return mav.MAVLink_set_attitude_target_message(int(math.floor(t_k * 1000 + 0.5)), 1, 1, 128,
                                                       [1, 0, 0, 0], 0.0, 0.0, 0.0, 0.6)
    t1 = frame()
    v.joint_torque(t1, (0.0, 0.1, 0.0), plant.t)      # torques flow: the next frames need both answers
    link.put(target(t1))
    plant.receive(plant.t)
    t2 = frame()
    link.put(target(t2))                               # the setpoint first: the frame waits for its torque
    plant.receive(plant.t)
    assert not advance(t2 + 0.010 + 0.003) and plant.lockstep.pending[0] == t2
    v.joint_torque(t2, (0.0, 0.2, 0.0), plant.t)      # now it is answered
    assert plant.lockstep.pending == type(plant.lockstep.pending)() or plant.lockstep.pending[0] > t2
    assert advance(t2 + 0.010 + 0.003)
    assert np.allclose(plant.world.members[0].backend.joint_torque, (0.0, 0.2, 0.0))   # applied at its due
    assert plant.lockstep.counts["late"] == 0 and v.joint_counts["waited"] == 1


# -- the law on this plant, behind the emulated rate loop (sil.manipulator_loop) --------------------
def fig_2_19_behind_the_rate_loop(reaction, seconds=20.0):
    from tps_control import trajectories as tr
    from tps_control.manipulator import ManipulatorController
    from tps_sim_bridge.sil.manipulator_loop import fly_manipulator_rate_loop
    ctl = ManipulatorController(ManipulatorParams(M, m, L), tr.Circle(center=(0.0, 0.0, 1.0), radius=1.0, period=5.0),
                                orientation_trajectory=tr.SwingDirection(math.pi / 4, 10.0))
    plant = backend("model", QuadrotorState(p=np.array((0.0, 0.0, 1.0))), reaction=reaction)
    return fly_manipulator_rate_loop(ctl, plant, seconds, disturbance=0.1, delay_s=0.0)


def test_fig_2_19_flies_behind_the_rate_loop_when_the_airframe_takes_no_reaction():
    """The thesis's assumption (the quadrotor's rotation undisturbed by the manipulator torque):
    through ArduCopter's rate PID on the rigid body the errors settle to a few cm and 0.02
    (35 mm / 0.013 RMS over [20, 30] s, docs/sitl.md)."""
    log = fig_2_19_behind_the_rate_loop("none")
    late = log.t >= 15.0
    eP, en = np.linalg.norm(log.position_error, axis=1)[late], log.orientation_error()[late]
    assert eP.max() < 0.05 and en.max() < 0.03, (eP.max(), en.max())
    assert np.all(np.abs(log.command_field("b_hat")) <= 0.4)


def test_with_the_reaction_on_the_airframe_the_law_loses_the_flight():
    """A motor in the joint puts -tau on the airframe: the law does not see it and the rate loop
    cannot reject it (up to 0.9 N m against 2 N m of authority): the quadrotor leaves the circle
    by far more than a metre -- why manipulator_circle.yaml flies reaction 'none'."""
    log = fig_2_19_behind_the_rate_loop("vehicle")
    assert np.linalg.norm(log.position_error, axis=1)[log.t >= 5.0].max() > 1.0
