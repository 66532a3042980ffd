"""Pick and place with the quadrotor-manipulator, the experiment of thesis 2.6.7 (Fig 2.21).

The mission is a reference P_star(t) for the quadrotor (a ``Trajectory``, so the
ManipulatorController samples it) plus a supervisor ``advance(t, |P - P_star|)`` called once
per control sample, before the controller's update. With the manipulator straight down,
n_star = (0, 0, 1) (n points from the end mass to the quadrotor), the end mass hangs L below
the vehicle, so the vehicle grasps at object + L e3. Phases (2.6.7: "the quadrotor moves over
the target point - target 1, it descends and it grasps the object ...; goes back to the initial
altitude and it moves to ... target 2; ... descends and drops the object"):

    move_to_pick   climb (if needed) to ``altitude``, then over target 1
    descend_pick   small rest-to-rest steps down to pick + L e3, each gated by the tolerance
    grasp          gated; event 'grasp' (end mass m -> m + object_mass); rest ``grasp_dwell`` s
    climb_pick     back to ``altitude``
    move_to_place  over target 2
    descend_place  gated steps down to place + L e3
    release        gated; event 'release' (end mass back to m); rest ``release_dwell`` s
    climb_place    back to ``altitude``
    done           rest there; event 'done'

Why steps: the TPS law needs p_star to the 4th derivative (Problem 2.3.1, g(t) = g e3 +
p_cm_star'' and two derivatives of it), so the descent cannot simply freeze mid-move - that
would jump p_star'' and beyond. Each step is a degree-9 C4 smoothstep (trajectories.Waypoints)
that starts and ends at rest, so stopping between steps keeps the reference C4. "The algorithm
pauses the descent phase until the position error returns within the tolerance region"
(2.6.7): before each step (and before the grasp or the release) |P - P_star| is compared with
``tolerance``; outside, the reference rests where it is (a pause, counted and timed), inside it
goes on. A step already under way is finished: pauses happen only at rest points.

Masses: on 'grasp' / 'release' the caller switches the end mass of the controller
(``ManipulatorController.set_params(params.with_end_mass(mission.end_mass(m_arm)))``: the centre
of mass and its reference p_cm_star = P_star - L m/(M+m) n_star (2.6.14) are recomputed, "the
controller is updated, and the center of mass is recomputed before a new desired trajectory is
set", 2.6.7) and of the plant. Both events fall at rest points of P_star, so the reference of
the quadrotor itself stays C4 across them; p_cm_star jumps with m, as in the thesis.

Units: m, s, kg, rad; world ENU. No rclpy.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from tps_control.trajectories import Trajectory, Waypoints

PHASES = ("move_to_pick", "descend_pick", "grasp", "climb_pick", "move_to_place", "descend_place",
          "release", "climb_place", "done")
EVENTS = ("grasp", "release", "pause", "resume", "done")
_MIN_MOVE = 1e-9     # m: shorter moves are dropped (a zero-length C4 segment is just a rest)
_T_EPS = 1e-9        # s: sample times summed in floating point land a hair before a stage's end


class MissionError(ValueError):
    """A bad mission parameter or call (the message names it)."""


def _point(name: str, x) -> np.ndarray:
    try:
        a = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise MissionError(f"{name} must be 3 numbers (m), got {x!r}") from None
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise MissionError(f"{name} must be 3 finite numbers (m), got {x!r}")
    return a.copy()


def _number(name: str, x, unit: str, low: float = -math.inf, strict: bool = True) -> float:
    try:
        v = float(x)
    except (TypeError, ValueError):
        raise MissionError(f"{name} must be a number ({unit}), got {x!r}") from None
    if not math.isfinite(v) or (v <= low if strict else v < low):
        bound = "" if low == -math.inf else f" {'>' if strict else '>='} {low:g}"
        raise MissionError(f"{name} must be finite{bound} ({unit}), got {x!r}")
    return v


@dataclass(frozen=True)
class PickAndPlaceSpec:
    """Every parameter of the mission, validated on construction (MissionError names the bad one).

    start (m): the vehicle's position when the mission starts (the reference rests there until
        the first ``advance``);
    pick, place (m): where the end mass grasps the object (target 1) and releases it (target 2),
        i.e. the object's position at those instants;
    manipulator_length (m): L; the vehicle grasps / releases at pick / place + L e3;
    altitude (m): the vehicle's z for the transits; above both grasp heights, so the hanging
        end mass clears the targets by (altitude - L - target z);
    object_mass (kg): added to the end mass between grasp and release;
    move_duration (s): each horizontal transit (one C4 segment);
    climb_duration (s): each vertical climb to ``altitude`` (one C4 segment, not gated);
    step (m): the largest descent step; the descent is split into equal steps no larger;
    step_duration (s): each descent step (one C4 segment);
    tolerance (m): |P - P_star| allowed at a gate (before each step, the grasp, the release);
    grasp_dwell, release_dwell (s, >= 0): rest after the grasp / release event, before the
        climb (the controller settles on the new mass);
    yaw (rad): the constant heading reference.

    A C4 smoothstep over a distance d in T s peaks at 2.46 d/T (m/s) and 9.37 d/T^2 (m/s^2);
    the controller refuses a reference whose g e3 + p_star'' falls below its bound
    (ControllerDomainError), so keep 9.37 step / step_duration^2 well under g."""

    start: np.ndarray
    pick: np.ndarray
    place: np.ndarray
    manipulator_length: float
    altitude: float
    object_mass: float
    move_duration: float
    climb_duration: float
    step: float
    step_duration: float
    tolerance: float
    grasp_dwell: float = 1.0
    release_dwell: float = 1.0
    yaw: float = 0.0

    def __post_init__(self):
        s = object.__setattr__
        for name in ("start", "pick", "place"):
            s(self, name, _point(name, getattr(self, name)))
        for name, unit in (("manipulator_length", "m"), ("object_mass", "kg"), ("move_duration", "s"),
                           ("climb_duration", "s"), ("step", "m"), ("step_duration", "s"),
                           ("tolerance", "m")):
            s(self, name, _number(name, getattr(self, name), unit, 0.0))
        for name in ("grasp_dwell", "release_dwell"):
            s(self, name, _number(name, getattr(self, name), "s", 0.0, strict=False))
        s(self, "yaw", _number("yaw", self.yaw, "rad"))
        s(self, "altitude", _number("altitude", self.altitude, "m"))
        L = self.manipulator_length
        for name, target in (("pick", self.pick), ("place", self.place)):
            if not self.altitude > target[2] + L:
                raise MissionError(
                    f"altitude {self.altitude:g} m must be above {name} z + manipulator_length = "
                    f"{target[2] + L:g} m (the grasp height), else there is nothing to descend")

    def grasp_point(self, target: np.ndarray) -> np.ndarray:
        """The vehicle's position with the end mass at ``target`` and n = e3."""
        return target + np.array((0.0, 0.0, self.manipulator_length))


@dataclass(frozen=True, eq=False)
class Stage:
    """One piece of the plan: a C4 rest-to-rest move a -> b in ``duration`` s (``move`` not None)
    or a rest at a; ``gated``: starts only inside the tolerance; ``event`` emitted at its start."""

    phase: str
    a: np.ndarray
    b: np.ndarray
    duration: float
    gated: bool = False
    event: str | None = None
    step: int | None = None              # index of a descent step within its phase
    move: Waypoints | None = field(default=None, compare=False)


@dataclass
class Pause:
    """A descent held at a rest point: phase, the step that waited (None: the grasp/release),
    when it began and ended (s; end None while it lasts), the error that started it (m)."""

    phase: str
    step: int | None
    t_start: float
    t_end: float | None
    error: float


class PickAndPlace(Trajectory):
    """The mission of the module docstring: ``sample(t)`` (the Trajectory API) gives P_star and
    its derivatives; ``advance(t, position_error_norm)`` moves the plan on and returns the
    events of this sample (a tuple of EVENTS names) or None."""

    def __init__(self, spec: PickAndPlaceSpec):
        if not isinstance(spec, PickAndPlaceSpec):
            raise MissionError(f"spec must be a PickAndPlaceSpec, got {type(spec).__name__}")
        super().__init__(spec.yaw, 0.0)
        self.spec = spec
        self.stages = self._plan(spec)
        self._i = 0                     # current stage
        self._t0: float | None = None   # its start time; None: not started (at a gate)
        self._t_last = -math.inf
        self.pauses: list[Pause] = []
        self.events: list[tuple[float, str]] = []
        self.phase_log: list[tuple[float, str]] = []   # (t, phase) when each phase began
        self.stage_log: list[tuple[float, int]] = []   # (t, index into stages) when each began
        self.carrying = False

    # -- the plan ------------------------------------------------------------------------
    @staticmethod
    def _plan(sp: PickAndPlaceSpec) -> list[Stage]:
        stages: list[Stage] = []

        def move(phase, a, b, duration, gated=False, step=None):
            if np.linalg.norm(b - a) > _MIN_MOVE:
                stages.append(Stage(phase, a, b, duration, gated, None, step, Waypoints([a, b], [duration])))
            return b

        def descend(phase, a, bottom):
            n = max(1, math.ceil((a[2] - bottom[2]) / sp.step - 1e-9))   # equal steps <= sp.step
            for k in range(n):
                b = a + (bottom - a) / (n - k)
                a = move(phase, a, b, sp.step_duration, gated=True, step=k)
            return bottom

        up = lambda q: np.array((q[0], q[1], sp.altitude))   # noqa: E731
        pick, place = sp.grasp_point(sp.pick), sp.grasp_point(sp.place)
        q = move("move_to_pick", sp.start, up(sp.start), sp.climb_duration)
        q = move("move_to_pick", q, up(pick), sp.move_duration)
        q = descend("descend_pick", q, pick)
        stages.append(Stage("grasp", q, q, sp.grasp_dwell, gated=True, event="grasp"))
        q = move("climb_pick", q, up(q), sp.climb_duration)
        q = move("move_to_place", q, up(place), sp.move_duration)
        q = descend("descend_place", q, place)
        stages.append(Stage("release", q, q, sp.release_dwell, gated=True, event="release"))
        q = move("climb_place", q, up(q), sp.climb_duration)
        stages.append(Stage("done", q, q, math.inf, event="done"))
        return stages

    # -- state ---------------------------------------------------------------------------
    @property
    def stage(self) -> Stage:
        return self.stages[self._i]

    @property
    def phase(self) -> str:
        """The current phase (PHASES); 'move_to_pick' before the first ``advance``."""
        return self.stage.phase

    @property
    def done(self) -> bool:
        return self.stage.phase == "done"

    @property
    def paused(self) -> bool:
        return bool(self.pauses) and self.pauses[-1].t_end is None

    @property
    def pause_count(self) -> int:
        return len(self.pauses)

    @property
    def stage_started_at(self) -> float | None:
        """When the current stage began (s); None while it waits at its gate."""
        return self._t0

    @property
    def stage_ends_at(self) -> float:
        """When the current stage will be complete (s); inf while waiting or when done."""
        return math.inf if self._t0 is None else self._t0 + self.stage.duration

    def end_mass(self, arm_mass: float) -> float:
        """The manipulator's end mass (kg) now: the bare arm's, plus the object while carried."""
        m = _number("arm_mass", arm_mass, "kg", 0.0)
        return m + self.spec.object_mass if self.carrying else m

    # -- supervisor ----------------------------------------------------------------------
    def advance(self, t: float, position_error_norm: float) -> tuple[str, ...] | None:
        """Move the plan to time t (s) given |P - P_star(t)| (m), the vehicle's error against
        this reference at t. Call once per control sample before the controller's update; t
        must not decrease. Several instantaneous transitions may happen at one t (a zero
        dwell); every transition lies at a rest point, so P_star(t) is the same before and
        after this call and the error passed in stays valid."""
        t = _number("t", t, "s")
        if t < self._t_last:
            raise MissionError(f"t went backwards: {t:g} s after {self._t_last:g} s")
        err = _number("position_error_norm", position_error_norm, "m", 0.0, strict=False)
        self._t_last = t
        out: list[str] = []
        while not self.done or self._t0 is None:
            st = self.stage
            if self._t0 is None:                     # at the gate of the current stage
                if st.gated and err > self.spec.tolerance:
                    if not self.paused:
                        self.pauses.append(Pause(st.phase, st.step, t, None, err))
                        out.append("pause")
                    break
                if self.paused:
                    self.pauses[-1].t_end = t
                    out.append("resume")
                self._start(t, out)
                if self.done:
                    break
            if t < self._t0 + st.duration - _T_EPS:   # a C4 rest point: within eps it is at rest
                break
            self._i += 1                             # stage complete: the next one waits at its gate
            self._t0 = None
        self.events.extend((t, e) for e in out)
        return tuple(out) or None

    def _start(self, t: float, out: list[str]) -> None:
        st = self.stage
        self._t0 = t
        self.stage_log.append((t, self._i))
        if not self.phase_log or self.phase_log[-1][1] != st.phase:
            self.phase_log.append((t, st.phase))
        if st.event is not None:
            out.append(st.event)
            if st.event in ("grasp", "release"):
                self.carrying = st.event == "grasp"

    # -- the reference -------------------------------------------------------------------
    def _position(self, t: float) -> np.ndarray:
        st = self.stage
        if st.move is not None and self._t0 is not None:
            return st.move.sample(t - self._t0).derivs   # at rest outside [0, duration]
        d = np.zeros((5, 3))
        d[0] = st.a                                  # waiting, dwelling or done: at rest
        return d
