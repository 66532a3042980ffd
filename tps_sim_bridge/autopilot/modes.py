"""The flight modes of the emulated ArduCopter.

``FlightModes``: mode changes (``set_mode``), the GUIDED take-off, the GUIDED target
setters the handlers call (ModeGuided::init / set_angle / pva_control_start / yaw state)
and the GUIDED, LAND, BRAKE and STABILIZE runners that turn the state into a ``Demand``
every 400 Hz step.
"""
from __future__ import annotations

import math

import numpy as np
from tps_sim_bridge.mavlink.dialect import mavlink

from tps_control.geometry import heading, rot_z, wrap_angle
from tps_sim_bridge.mavlink import frames_ned as fn

from tps_sim_bridge.autopilot.pos_control import PosControlParams, attitude_from_accel
from tps_sim_bridge.autopilot.vehicle_state import (BRAKE, GUID_OPT_NO_POS_XY, GUID_OPT_NO_VEL_XY, GUIDED, LAND, MODE_NAMES,
                            REQUIRES_POSITION, Demand, VehicleState)


class FlightModes(VehicleState):
    """Mode switching and the mode runners; GUIDED's setters live here, next to the
    runner that reads what they set, rather than with the messages that call them."""

    def timeout_s(self) -> float:
        return max(float(self.params["GUID_TIMEOUT"]), 0.1)

    def set_mode(self, mode: int, t: float) -> bool:
        if mode == self.mode:
            return True
        if mode not in MODE_NAMES:
            self._text(mavlink.MAV_SEVERITY_WARNING, f"No such mode {mode}")
            return False
        if self.armed and mode in REQUIRES_POSITION and not self.position_ok(t):
            self._text(mavlink.MAV_SEVERITY_WARNING, f"Mode change failed: {MODE_NAMES[mode]} requires position")
            return False
        self.mode = mode
        est = self.estimate
        if mode == GUIDED:
            self._guided_init(t)
            self._ang = None
        elif mode in (LAND, BRAKE) and est is not None:
            self.pos.hold(est.p, est.v)
        self._yaw_target = heading(est.R) if est is not None else None
        self._yaw_rate = 0.0
        self._takeoff_alt = None
        return True

    def _takeoff(self, alt_m: float, t: float) -> bool:
        est = self.estimate
        if not (self.armed and self.land_complete and self.mode == GUIDED and est is not None):
            return False
        if not math.isfinite(alt_m) or alt_m <= est.p[2]:
            return False
        self.submode = "takeoff"
        self.pos.hold(est.p, est.v)
        self._takeoff_alt = alt_m
        self.takeoff_complete = False
        self.auto_armed = True
        self.land_complete = False
        self._last_target_t = t
        return True

    def _guided_init(self, t: float, why: str | None = None) -> None:
        """ModeGuided::init(true): VelAccel with zero velocity and acceleration (stop, hold)."""
        if why:
            self.events.append(why + " -> stop and hold")
        self.submode = "velaccel"
        est = self.estimate
        if est is not None:
            self.pos.hold(est.p, est.v)
        else:
            self._need_init = True
        self.pos.v_t = np.zeros(3)
        self.pos.a_t = np.zeros(3)
        self._yaw_rate = 0.0
        self._last_target_t = t

    def _set_angle(self, R_d, omega, value, use_thrust, t):
        tr = self.estimate
        if self.submode != "angle":
            self.submode = "angle"
            if not self.pos.active_z and tr is not None:
                self.pos.init_z(tr.p, tr.v)
        elif not use_thrust and self._ang is not None and self._ang[4] and tr is not None:
            self.pos.init_z(tr.p, tr.v)
        self._ang = (R_d, omega, value if use_thrust else 0.0, 0.0 if use_thrust else value, use_thrust)
        self._last_target_t = t

    def _start_pva(self, sub: str) -> None:
        """pva_control_start: targets start at the current position and velocity."""
        est = self.estimate
        if self.submode != sub:
            self.submode = sub
            if est is not None:
                self.pos.hold(est.p, est.v)
                self.pos.v_t = est.v.copy()
        self._timed_out_held = False

    def _set_yaw(self, yaw_target, yaw_rate):
        if yaw_target is not None:
            self._yaw_target, self._yaw_rate = yaw_target, yaw_rate
        elif yaw_rate != 0.0:
            self._yaw_rate = yaw_rate
        else:
            self._yaw_rate = 0.0

    def _run_mode(self, t: float, dt: float, est) -> Demand:
        """The armed vehicle's demand from its mode's runner (STABILIZE's for any other)."""
        if self.mode == GUIDED:
            return self._run_guided(t, dt, est)
        if self.mode == LAND:
            return self._run_land(t, dt, est)
        if self.mode == BRAKE:
            return self._run_brake(t, dt, est)
        return self._run_stabilize(t, dt, est)

    def _idle(self, est) -> Demand:
        self.pos.hold(est.p, est.v)
        self.pos.integral_z = 0.0
        self._yaw_target = heading(est.R)
        return Demand("idle")

    def _pos_demand(self, dt, est, stab_pos_xy=True, stab_vel_xy=True) -> Demand:
        a = self.pos.update(dt, est.p, est.v, stab_pos_xy, stab_vel_xy)
        self._yaw_target = wrap_angle(self._yaw_target + self._yaw_rate * dt)
        R_d, _ = attitude_from_accel(a, self._yaw_target, self.pos.params.angle_max, self.cfg.gravity)
        hover = float(self.params["MOT_THST_HOVER"])
        throttle = hover * (self.cfg.gravity + a[2]) / self.cfg.gravity
        return Demand("attitude", throttle=min(max(throttle, 0.0), 1.0), R_d=R_d,
                      omega_d=np.array((0.0, 0.0, self._yaw_rate)),
                      boost_cos_target=float(est.R[2, 2]) if self.params["ATC_ANGLE_BOOST"] else None)

    def _run_guided(self, t, dt, est) -> Demand:
        timed_out = t - self._last_target_t > self.timeout_s()
        if self.submode == "angle":
            return self._angle_run(t, dt, est, timed_out)
        if self.submode == "takeoff":
            if not self.auto_armed:
                return self._idle(est)
            prm = self.pos.params
            self.pos.v_t = np.zeros(3)
            self.pos.a_t = np.zeros(3)
            dz = self._takeoff_alt - self.pos.p_t[2]
            self.pos.p_t[2] += min(dz, prm.speed_up * dt) if dz > 0 else 0.0
            if not self.takeoff_complete and abs(self._takeoff_alt - est.p[2]) < self.cfg.takeoff_tolerance_m:
                self.takeoff_complete = True
            return self._pos_demand(dt, est)
        if not self.auto_armed or self.land_complete:
            return self._idle(est)
        opts = int(self.params["GUID_OPTIONS"])
        if self.submode in ("accel", "velaccel", "posvelaccel") and timed_out:
            if not self._timed_out_held:   # zero velocity and acceleration: stop here
                self._timed_out_held = True
                self.pos.hold(est.p, est.v)
            self._yaw_rate = 0.0
        if self.submode == "pos" and timed_out:
            self._yaw_rate = 0.0
        return self._pos_demand(dt, est, not opts & GUID_OPT_NO_POS_XY, not opts & GUID_OPT_NO_VEL_XY)

    def _angle_run(self, t, dt, est, timed_out) -> Demand:
        R_d, omega, thrust, climb, use_thrust = self._ang
        prm = self.pos.params
        if not use_thrust:
            climb = min(max(climb, -prm.speed_down), prm.speed_up)
        if timed_out:
            R_d = rot_z(self._yaw_target)
            omega = np.zeros(3)
            climb = 0.0
            if use_thrust:
                self.pos.init_z(est.p, est.v)
                use_thrust = False
            self._ang = (R_d, omega, 0.0, 0.0, False)
        positive = (thrust if use_thrust else climb) > 0.0
        if self.armed and positive:
            self.auto_armed = True
        if not self.auto_armed or (self.land_complete and not positive):
            self.pos.init_z(est.p, est.v)
            return self._idle(est)
        if self.land_complete and positive:
            self.land_complete = False
            self.pos.init_z(est.p, est.v)
        if R_d is not None:
            self._yaw_target = heading(R_d)
        # ModeGuided::angle_control_run: thrust -> set_throttle_out(thrust, true, ...), i.e.
        # with angle boost; climb rate -> D_set_pos_target_from_climb_rate_ms and the z
        # controller, whose set_throttle_out also boosts. Both divide by the current lean.
        boost = self.params["ATC_ANGLE_BOOST"]
        if use_thrust:
            throttle = max(thrust, 0.0)   # AP_Motors constrains the throttle to 0..1
        else:
            self.pos.set_climb_rate(climb)
            a = self.pos.update(dt, est.p, est.v)
            hover = float(self.params["MOT_THST_HOVER"])
            throttle = min(max(hover * (self.cfg.gravity + a[2]) / self.cfg.gravity, 0.0), 1.0)
        kind = "rates" if R_d is None else "attitude"
        return Demand(kind, throttle=throttle, R_d=R_d, omega_d=np.array(omega, float),
                      boost_cos_target=float(est.R[2, 2]) if boost else None)

    def _run_land(self, t, dt, est) -> Demand:
        if self.land_complete:
            self.disarm("landed")
            return Demand("off")
        if not self.auto_armed and self.land_complete:
            return self._idle(est)
        alt = est.p[2]
        speed = float(self.params["LAND_SPEED"]) * 0.01
        if alt > float(self.params["LAND_ALT_LOW"]) * 0.01:
            speed = max(speed, float(self.params["WPNAV_SPEED_DN"]) * 0.01)
        self.pos.v_t[:2] = 0.0
        self.pos.a_t = np.zeros(3)
        self.pos.v_t[2] = -speed
        self._yaw_rate = 0.0
        stab = self.position_ok(t)
        return self._pos_demand(dt, est, stab, stab)

    def _run_brake(self, t, dt, est) -> Demand:
        if self.land_complete:
            return self._idle(est)
        self.pos.v_t = np.zeros(3)
        self.pos.a_t = np.zeros(3)
        self._yaw_rate = 0.0
        saved = self.pos.params
        self.pos.params = PosControlParams(**{**saved.__dict__, "accel_xy": self.cfg.brake_accel})
        try:
            return self._pos_demand(dt, est)
        finally:
            self.pos.params = saved

    def _run_stabilize(self, t, dt, est) -> Demand:
        rc = self._rc_effective()
        norm = [min(max((c - 1500) / 500.0, -1.0), 1.0) for c in rc]
        thr_in = min(max((rc[2] - 1000) / 1000.0, 0.0), 1.0)
        if thr_in <= 0.0 and self.land_complete:
            return self._idle(est)
        angle_max = float(self.params["ANGLE_MAX"]) * 0.01 * math.pi / 180.0
        roll_ned, pitch_ned = norm[0] * angle_max, norm[1] * angle_max
        yaw_rate_ned = norm[3] * math.radians(float(self.params["PILOT_Y_RATE"]))
        self._yaw_target = wrap_angle(self._yaw_target - yaw_rate_ned * dt)
        yaw_ned = math.pi / 2 - self._yaw_target
        R_d = fn.rot_ned_frd_to_enu_flu(fn.rot_from_euler_zyx(roll_ned, pitch_ned, yaw_ned))
        # Mode::get_pilot_desired_throttle: mid stick = hover, expo curve through it
        # (mid stick 500 of 0..1000: the normalised input equals thr_in)
        mid = float(self.params["MOT_THST_HOVER"])
        expo = min(max(-(mid - 0.5) / 0.375, -0.5), 1.0)
        throttle = thr_in * (1.0 - expo) + expo * thr_in ** 3
        return Demand("attitude", throttle=min(max(throttle, 0.0), 1.0), R_d=R_d,
                      omega_d=np.array((0.0, 0.0, -yaw_rate_ned)),
                      boost_cos_target=float(est.R[2, 2]) if self.params["ATC_ANGLE_BOOST"] else None)
