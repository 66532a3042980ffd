"""Thesis 2.6.7 in process: the pick-and-place mission of Fig 2.21 (descent paused while the
position error is outside the tolerance, end mass switched at the grasp and the release), and
the comparison of Fig 2.20 between the manipulator-aware law (2.6.29) and a plain quadrotor
controller that does not know the manipulator is there."""
import math
import time
from types import SimpleNamespace

import numpy as np
import pytest

from tps_control import trajectories as tr
from tps_control.geometry import S
from tps_control.manipulator import ManipulatorController, ManipulatorParams
from tps_control.pick_and_place import PHASES, MissionError, PickAndPlace, PickAndPlaceSpec
from tps_control.quadrotor import QuadrotorController, QuadrotorParams
from tps_control.tps import TPSController
from tps_sim_bridge.plant.manipulator import ManipulatorPlant, ManipulatorState
from tps_sim_bridge.sil.closed_loop import fly_manipulator

E3 = np.array((0.0, 0.0, 1.0))
M, L = 1.442, 0.35          # IRIS+ and the bar of 2.6.6 / 2.6.7
ARM = 0.05                  # kg: the bare arm's end mass (gripper), chosen here
OBJECT = 0.3                # kg: the object (the IRIS+ payload is 0.4 kg, 2.6.7)
B = 0.1                     # N: the thrust disturbance of 2.6.6
RATE, STEP = 200.0, 2e-3    # control rate (Hz) and physics step (s)


def spec(**kw):
    """Targets 1.9 m apart, objects 5 cm above the floor; transits at 1.25 m (the end mass
    then clears the objects by 0.85 m); the descent in steps of at most 0.2 m, 1 s each
    (9.37 * 0.17 / 1 = 1.6 m/s^2 peak). The thesis gives no figures for any of these."""
    args = dict(start=(0.0, 0.0, 1.25), pick=(1.0, 0.0, 0.05), place=(-0.8, 0.6, 0.05), manipulator_length=L,
                altitude=1.25, object_mass=OBJECT, move_duration=4.0, climb_duration=2.0, step=0.2,
                step_duration=1.0, tolerance=0.04, grasp_dwell=1.0, release_dwell=1.0)
    args.update(kw)
    return PickAndPlaceSpec(**args)


def straight_down(P, m, V=(0.0, 0.0, 0.0), r=E3, b=0.0):
    """The plant at P with the manipulator straight down (n = e3), both bodies at velocity V,
    thrust axis r, thrust disturbance b (N)."""
    P, V, r = np.asarray(P, float), np.asarray(V, float), np.asarray(r, float)
    return ManipulatorPlant(ManipulatorParams(M, m, L),
                            ManipulatorState(P - L * E3, V.copy(), P.copy(), V.copy(), r / np.linalg.norm(r)), b)


# -- the mission logic alone (no flight) ----------------------------------------------------

def test_bad_parameters_are_refused_by_name():
    for field, value in (("tolerance", 0.0), ("step", -0.1), ("object_mass", math.nan),
                         ("move_duration", "fast"), ("grasp_dwell", -1.0), ("pick", (1.0, 2.0))):
        with pytest.raises(MissionError, match=field):
            spec(**{field: value})
    with pytest.raises(MissionError, match="altitude"):
        spec(altitude=0.3)            # below pick z + L = 0.4 m: nothing to descend
    m = PickAndPlace(spec())
    m.advance(1.0, 0.0)
    with pytest.raises(MissionError, match="backwards"):
        m.advance(0.5, 0.0)
    with pytest.raises(MissionError, match="position_error_norm"):
        m.advance(1.5, -1.0)


def test_descent_waits_at_a_rest_point_and_the_reference_stays_c4():
    """Driven by a scripted error: outside the tolerance from 6.3 s to 8.0 s, during the third
    step of the first descent (4-9 s: five steps of 0.17 m). The step under way finishes; the
    next waits at rest until the error is back; the reference is C4 throughout."""
    sp = spec()
    m = PickAndPlace(sp)
    dt, ts, rows, stage = 0.005, [], [], []
    for k in range(int(40.0 / dt)):
        t = k * dt
        m.advance(t, 0.1 if 6.3 <= t < 8.0 else 0.0)
        ts.append(t)
        rows.append(m.sample(t).derivs)
        stage.append(len(m.stage_log))
        if m.done:
            break
    ts, d, stage = np.array(ts), np.array(rows), np.array(stage)
    assert m.done and [p for _, p in m.phase_log] == list(PHASES)
    (pause,) = m.pauses
    assert (pause.phase, pause.step) == ("descend_pick", 3)
    assert 6.3 <= pause.t_start < 8.0 and pause.t_end == pytest.approx(8.0)
    held = (ts >= pause.t_start) & (ts < pause.t_end)
    assert np.ptp(d[held, 0, 2]) == 0.0 and np.all(d[held, 1:] == 0.0)
    # derivatives 0..3: a sample-to-sample change within dt times the next derivative's bound
    for k in range(4):
        jump = np.max(np.abs(np.diff(d[:, k], axis=0)))
        assert jump <= 1.01 * dt * np.max(np.abs(d[:, k + 1])) + 1e-12, k
    # and the 4th: each stage, evaluated when the next begins, is at rest where the next starts
    assert [i for _, i in m.stage_log] == list(range(len(m.stages)))
    for (ta, i), (tb, _) in zip(m.stage_log, m.stage_log[1:]):
        a, b = m.stages[i], m.stages[i + 1]
        end = a.move.sample(tb - ta).derivs if a.move is not None else np.vstack((a.a, np.zeros((4, 3))))
        assert np.all(end[1:] == 0.0) and np.allclose(end[0], b.a, rtol=0.0, atol=1e-12), (a.phase, b.phase)
    joins = np.nonzero(np.diff(stage))[0] + 1
    assert np.all(d[joins, 1:] == 0.0)
    # gated stages (descent steps, grasp, release) all started inside the tolerance
    gated = [t for t, i in m.stage_log if m.stages[i].gated]
    assert gated and not any(6.3 <= t < 8.0 for t in gated)
    assert m.stages[-1].a == pytest.approx((sp.place[0], sp.place[1], sp.altitude))


# -- a: the mission flown ---------------------------------------------------------------------

PUSH_STEP, PUSH = 2, np.array((0.3, 0.0, 0.0))   # m/s on both bodies, 0.3 s before that step ends


@pytest.fixture(scope="module")
def flown_mission():
    """fly_manipulator at 200 Hz with b = 0.1 N; ``between`` measures |P - P_star|, advances
    the mission, applies the mass switches to controller and plant, and gives the whole
    vehicle a 0.3 m/s gust late in the third step of the second descent (the turbulence near
    the target of 2.6.7), which leaves it outside the tolerance when that step ends."""
    sp = spec()
    mission = PickAndPlace(sp)
    ctl = ManipulatorController(ManipulatorParams(M, ARM, L), mission, orientation_trajectory=E3)
    plant = straight_down(sp.start, ARM, b=B)
    rec = {"masses": []}

    def between(t, plant, ctl):
        s = plant.state
        events = mission.advance(t, float(np.linalg.norm(s.P - mission.sample(t).pos)))
        st = mission.stage
        if (mission.phase == "descend_place" and st.step == PUSH_STEP and "push" not in rec
                and t >= mission.stage_ends_at - 0.3):
            rec["push"] = t
            s.V, s.v = s.V + PUSH, s.v + PUSH
        for e in events or ():
            if e in ("grasp", "release"):
                m = mission.end_mass(ARM)
                ctl.set_params(ctl.params.with_end_mass(m))
                plant.set_end_mass(m)
                rec[e] = (s.p.copy(), float(np.linalg.norm(s.P - mission.sample(t).pos)),
                          float(np.linalg.norm((s.P - s.p) / L - E3)))
                rec["masses"].append((e, ctl.params.m, plant.params.m))
            if e == "done":
                rec["done"] = (t, s.P.copy())

    t0 = time.perf_counter()
    log = fly_manipulator(ctl, plant, 31.0, control_rate=RATE, physics_step=STEP, between=between)
    rec["wall"] = time.perf_counter() - t0
    return sp, mission, log, rec


def test_pick_and_place_completes(flown_mission):
    sp, mission, log, rec = flown_mission
    assert mission.done, mission.phase
    assert [p for _, p in mission.phase_log] == list(PHASES)
    assert rec["masses"] == [("grasp", pytest.approx(ARM + OBJECT), pytest.approx(ARM + OBJECT)),
                             ("release", pytest.approx(ARM), pytest.approx(ARM))]
    for event, target in (("grasp", sp.pick), ("release", sp.place)):
        p, e_P, e_n = rec[event]
        # the gate let it happen only inside the tolerance; the end mass adds the bar's tilt
        assert e_P <= sp.tolerance and np.linalg.norm(p - target) <= e_P + L * e_n + 1e-9
    grasp_err, place_err = (float(np.linalg.norm(rec[e][0] - q)) for e, q in (("grasp", sp.pick),
                                                                              ("release", sp.place)))
    assert grasp_err < 0.05 and place_err < 0.05          # "within a few cm" of the targets
    t_done, P_done = rec["done"]
    assert np.linalg.norm(P_done - mission.stages[-1].a) < 0.05
    print(f"\npick and place: done at {t_done:.2f} s, object {place_err * 100:.1f} cm from target 2 "
          f"(grasped {grasp_err * 100:.1f} cm from target 1), {mission.pause_count} pause(s): "
          + ", ".join(f"{p.phase}[{p.step}] {p.t_start:.2f}-{p.t_end:.2f} s" for p in mission.pauses)
          + f"; wall {rec['wall']:.1f} s")


def test_descent_pauses_while_outside_the_tolerance_and_resumes_inside(flown_mission):
    sp, mission, log, rec = flown_mission
    err = np.linalg.norm(log.position_error, axis=1)
    z_ref = log.reference[:, 2]
    forced = [p for p in mission.pauses if p.phase == "descend_place" and p.t_start >= rec["push"]]
    assert len(forced) == 1 and forced[0].step == PUSH_STEP + 1
    for p in mission.pauses:
        assert p.t_end is not None and p.t_end > p.t_start
        held = (log.t >= p.t_start - 1e-9) & (log.t < p.t_end - 1e-9)
        assert held.sum() >= 2
        assert np.ptp(z_ref[held]) == 0.0                     # the descent stood still ...
        assert np.all(err[held] > sp.tolerance)               # ... while the error was outside
        k = int(np.argmin(np.abs(log.t - p.t_end)))
        assert err[k] <= sp.tolerance                         # it went on once back inside
        later = (log.t > p.t_end + 0.5 * sp.step_duration) & (log.t < p.t_end + sp.step_duration)
        if p.phase.startswith("descend"):
            assert np.all(z_ref[later] < z_ref[k])            # and the reference went down again
    # no gated stage (descent step, grasp, release) ever started outside the tolerance
    for t, i in mission.stage_log:
        if mission.stages[i].gated:
            assert err[int(np.argmin(np.abs(log.t - t)))] <= sp.tolerance, (t, mission.stages[i].phase)


# -- b: manipulator-aware law vs a plain quadrotor controller (Fig 2.20) ---------------------

M_LOAD = 0.35          # kg, the load of 2.6.6 (2.6.7's bar carries 0.355 kg)
SERVO_WN, SERVO_ZETA = 10.0, 1.0   # rad/s, -: the joint servo's natural frequency and damping


class Diverged(RuntimeError):
    """The thrust axis went below the horizon: no zero-heading attitude, the flight is lost."""


def attitude_from_thrust_axis(r):
    """R with R e3 = r and zero heading: the minimal rotation from e3 to r (Rodrigues,
    R = I + S(k) + S(k)^2 / (1 + c), k = e3 x r, c = e3 . r); r below the horizon: Diverged."""
    c = float(r[2])
    if c <= 0.0:
        raise Diverged(f"thrust axis {np.round(r, 3).tolist()} below the horizon")
    K = S(np.cross(E3, r))
    return np.eye(3) + K + K @ K / (1.0 + c)


class ObliviousQuadrotor:
    """A plain QuadrotorController (rate level, TPS gains of 2.4.6: v_theta 50, k_theta 1,
    Example 2.2.1's double integrator) that sees only the quadrotor (P, V) and believes its mass
    is ``mass``; the manipulator is held by its own joint servo, a PD on the joint torque
    tau = k_p S(n) e3 - k_d omega (omega = S(n)(V - v)/L) that the flight controller knows
    nothing of. On the plant (2.6.7) this torque gives n'' = (M+m)/(M m L^2) (k_p Pi(n) e3 -
    k_d n'), so k_p = I w_n^2, k_d = 2 zeta w_n I with I = M m L^2/(M+m).

    ``update`` / ``law`` / ``estimator`` are the ManipulatorController's, so fly_manipulator
    flies it sampled or continuous. The plant has r only: R is the zero-heading attitude of r
    and the body rates go back to the world as varpi = R omega_body. The body rates fed back to
    the quadrotor law are zero: at rate level it uses only steps 1-2 of the TPS, functions of
    (p, v, r), not of omega. ``errors`` keeps (t, |P - P_star|) per sample, which survives a
    Diverged flight."""

    estimator = None

    def __init__(self, mass: float, trajectory, plant_params: ManipulatorParams):
        self.quad = QuadrotorController(QuadrotorParams(mass=mass), trajectory, tps=TPSController(), level="rate")
        pp = plant_params
        inertia = pp.M * pp.m * pp.L ** 2 / (pp.M + pp.m)
        self.k_p, self.k_d = inertia * SERVO_WN ** 2, 2.0 * SERVO_ZETA * SERVO_WN * inertia
        self.L = pp.L
        self.errors = []

    def law(self, t, P, V, p, v, r, b_hat=0.0):
        R = attitude_from_thrust_axis(r)
        cmd = self.quad.update(t, P, V, R, np.zeros(3))
        n = (P - p) / np.linalg.norm(P - p)
        tau = self.k_p * np.cross(n, E3) - self.k_d * np.cross(n, V - v) / self.L
        return SimpleNamespace(thrust=cmd.thrust, angular_velocity=R @ cmd.body_rates, joint_torque=tau,
                               reference=cmd.reference, direction_reference=E3), 0.0

    def update(self, t, P, V, p, v, r):
        self.errors.append((t, float(np.linalg.norm(P - self.quad.trajectory.sample(t).pos))))
        return self.law(t, P, V, p, v, r)[0]


def circle():
    """Fig 2.19's circle (1 m, 0.2 rev/s) at 1 m altitude."""
    return tr.Circle(center=(0.0, 0.0, 1.0), radius=1.0, period=5.0)


def rms(t, err, t0, t1):
    w = (t >= t0) & (t <= t1)
    return float(np.sqrt(np.mean(err[w] ** 2))) if w.any() else math.nan


def compare(flights: dict, duration: float, control_rate, physics_step: float) -> dict:
    """Fly each controller on its own plant, all started on the reference (see the test);
    name -> (RMS over [0, duration], RMS over its second half, None or how it was lost)."""
    ref0 = circle().sample(0.0)
    out = {}
    for name, ctl in flights.items():
        plant = straight_down(ref0.pos, M_LOAD, ref0.vel, 9.81 * E3 + ref0.acc)
        lost = None
        try:
            log = fly_manipulator(ctl, plant, duration, control_rate=control_rate, physics_step=physics_step,
                                  log_every=1 if control_rate else 5)
            t, err = log.t, np.linalg.norm(log.position_error, axis=1)
        except Diverged as exc:
            lost = f"lost at {plant.t:.2f} s ({exc})"
            t, err = (np.array(c) for c in zip(*ctl.errors))
        out[name] = (rms(t, err, 0.0, duration), rms(t, err, duration / 2, duration), lost)
    label = f"{control_rate:g} Hz hold" if control_rate else f"continuous, RK4 step {physics_step:g} s"
    for name, (whole, late, lost) in out.items():
        print(f"  [{label}] {name:22s} RMS |P - P*| {whole * 1e3:9.3g} mm (0-{duration:g} s), "
              f"{late * 1e3:9.3g} mm ({duration / 2:g}-{duration:g} s)" + (f"; {lost}" if lost else ""))
    return out


def test_manipulator_aware_law_tracks_better_than_a_plain_quadrotor_controller():
    """Fig 2.20's comparison. Same plant (M = 1.442 kg, m = 0.35 kg, L = 0.35 m, b = 0), same
    circle, every flight started on the reference (P = P_star(0), V = P_star'(0), n = e3 with
    the bar moving with the vehicle, r along g e3 + P_star''(0)): what each leaves is then the
    manipulator's doing, not the convergence of the double-integrator law they share (from rest
    that transient, some 40 cm RMS over 12 s for either, swamps the difference).

    Continuous loop (no hold): the aware law tracks exactly, the oblivious one keeps the error
    of the bar it does not model (the servo lets n tilt to balance the end mass's centripetal
    force). At the 200 Hz hold both errors are a few mm and the hold's share is of the same
    size as the manipulator's (the aware law's estimator also reads the hold's residual as a
    thrust disturbance, b_hat != 0 with b = 0, and loses a few mm of altitude to it): printed,
    bounded, not ranked. A plain
    controller that takes the vehicle for M alone must find m g / M = 2.38 m/s^2 of extra lift
    in its bounded double-integrator law (u_inf = 1.38 m/s^2 for Example 2.2.1): it cannot hold
    altitude, and its run is reported up to where it was lost."""
    prm = ManipulatorParams(M, M_LOAD, L)
    duration = 8.0
    servo = ObliviousQuadrotor(M, circle(), prm)
    print(f"\nFig 2.20 in simulation; the plain controller's joint servo: w_n {SERVO_WN:g} rad/s, "
          f"zeta {SERVO_ZETA:g}, k_p {servo.k_p:.3f} N m/rad, k_d {servo.k_d:.3f} N m s/rad")
    cont = compare({"aware (2.6.29)": ManipulatorController(prm, circle(), orientation_trajectory=E3),
                    "plain, mass M+m": ObliviousQuadrotor(M + M_LOAD, circle(), prm)}, duration, None, 5e-3)
    held = compare({"aware (2.6.29)": ManipulatorController(prm, circle(), orientation_trajectory=E3),
                    "aware, no estimator": ManipulatorController(prm, circle(), orientation_trajectory=E3,
                                                                 estimator=None),
                    "plain, mass M+m": ObliviousQuadrotor(M + M_LOAD, circle(), prm),
                    "plain, mass M": servo}, duration, RATE, STEP)
    aware, plain = cont["aware (2.6.29)"], cont["plain, mass M+m"]
    assert aware[2] is None and plain[2] is None
    # the comparison about the manipulator: the oblivious law leaves an error the aware one has not
    assert plain[1] > 1e-4 and aware[0] < 0.1 * plain[0] and aware[1] < 0.1 * plain[1], (aware, plain)
    # sampled at 200 Hz: both fly the circle to within a centimetre; mass M alone is lost
    for name in ("aware (2.6.29)", "aware, no estimator", "plain, mass M+m"):
        assert held[name][2] is None and held[name][0] < 0.01, (name, held[name])
    assert held["plain, mass M"][2] is not None or held["plain, mass M"][1] > 0.1
    assert held["plain, mass M"][0] > 10 * max(held["aware (2.6.29)"][0], held["plain, mass M+m"][0])
