"""Rotor drag of a quadrotor: the force that makes real vehicles lag a fast reference.

A rotor moving edgewise through the air tilts its thrust back (blade flapping) and its
blades see an asymmetric inflow (induced drag): together the "H-force", opposite the
body's horizontal air velocity and proportional to the thrust. Climbing through its own
inflow costs a rotor thrust in proportion to the climb rate. As accelerations, with
v_b = R^T (v - w) the body-axis air velocity (w the wind) and s = T / (m g):

    a_drag = -R (s d_x v_b,x, s d_y v_b,y, d_z v_b,z)

so at hover thrust (s = 1) it is the linear model -R diag(d) R^T (v - w) of Faessler,
Franchi and Scaramuzza (RA-L 2018), which tps_control.QuadrotorParams.rotor_drag
compensates; away from hover the horizontal part scales with the thrust, which the
controller's model does not know. d in 1/s, World ENU, body FLU. No rclpy.
"""
from __future__ import annotations


# linear rotor drag per unit mass at hover thrust (1/s). IRIS: RotorS' iris model (four rotors
# of rotor_drag_coefficient 8.06e-5 N s/m per rad/s at the 1.5 kg hover speed 656 rad/s: 4 x 656
# x 8.06e-5 / 1.5 = 0.14 /s); small: a 30 g vehicle, whose drag per unit mass is several times
# larger (chosen to give the ~0.1 m uncompensated circle error measured on such a vehicle).
# d_z (climb-rate thrust loss) is an estimate for both, a third of the horizontal value.
IRIS_ROTOR_DRAG = (0.14, 0.14, 0.05)
SMALL_ROTOR_DRAG = (0.5, 0.5, 0.17)


def rotor_drag_accel(R, v_air, thrust_ratio: float, d) -> tuple[float, float, float]:
    """a_drag (m/s^2, world) of the module docstring; R a 3x3 nested sequence (rows),
    v_air (m/s, world), thrust_ratio = T / (m g). Plain floats: this runs inside RK4 stages."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R
    vx, vy, vz = v_air
    bx = r00 * vx + r10 * vy + r20 * vz
    by = r01 * vx + r11 * vy + r21 * vz
    bz = r02 * vx + r12 * vy + r22 * vz
    s = max(thrust_ratio, 0.0)
    ax, ay, az = -s * d[0] * bx, -s * d[1] * by, -d[2] * bz
    return (r00 * ax + r01 * ay + r02 * az,
            r10 * ax + r11 * ay + r12 * az,
            r20 * ax + r21 * ay + r22 * az)
