"""The scalar functions of the bounded double-integrator law (thesis 2.2.5).

Each function takes a float (the law is applied per axis) and returns its value
together with the derivatives the TPS law needs; plain ``math`` on floats is several
times faster than numpy on 3-element arrays, which matters inside a 200 Hz loop.

* ``SigmoidSaturation`` is a member of the class Sigma of Definition 2.2.10:
  sigma(s) = bar * s / sqrt(scale^2 + s^2), so sigma(s) s > 0, sigma' > 0, |sigma| < bar,
  sup |sigma'| = bar / scale. Example 2.2.1 uses bar = 0.25 (sigma) and 0.70 (rho), scale 1.
* ``OmegaPolynomial`` is the Omega of Example 2.2.1: odd, Omega''' = 0 on [0, 1),
  Omega''' = s - 1 on [1, 2], Omega''' = 1 beyond 2, Omega(0) = 0, Omega'(0) = 1,
  Omega''(0) = 0 -- integrated here in closed form (piecewise polynomial, C3), and
  optionally stretched by ``width`` (Omega_w(v) = w Omega(v / w), linear on [-w, w]).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from tps_control.errors import positive


@dataclass(frozen=True)
class SigmoidSaturation:
    """sigma(s) = bar s / sqrt(scale^2 + s^2), a member of Sigma (Definition 2.2.10)."""

    bar: float
    scale: float = 1.0

    def __post_init__(self):
        object.__setattr__(self, "bar", positive("bar", self.bar))
        object.__setattr__(self, "scale", positive("scale", self.scale))

    @property
    def slope_max(self) -> float:
        """sup_s |sigma'(s)| = sigma'(0) = bar / scale."""
        return self.bar / self.scale

    def __call__(self, s: float) -> float:
        return self.bar * s / math.sqrt(self.scale * self.scale + s * s)

    def derivatives(self, s: float) -> tuple[float, float, float, float]:
        """(sigma, sigma', sigma'', sigma''') at s.

        With h = (l^2 + s^2)^(-1/2): sigma = bar s h, sigma' = bar l^2 h^3,
        sigma'' = -3 bar l^2 s h^5, sigma''' = -3 bar l^2 (l^2 - 4 s^2) h^7.
        """
        l2 = self.scale * self.scale
        h2 = 1.0 / (l2 + s * s)
        h = math.sqrt(h2)
        b = self.bar
        d1 = b * l2 * h * h2
        return b * s * h, d1, -3.0 * s * h2 * d1, -3.0 * (l2 - 4.0 * s * s) * h2 * h2 * d1

    def integral(self, s: float) -> float:
        """int_0^s sigma = bar (sqrt(scale^2 + s^2) - scale)."""
        return self.bar * (math.sqrt(self.scale * self.scale + s * s) - self.scale)


@dataclass(frozen=True)
class OmegaPolynomial:
    """Omega of Example 2.2.1 (closed form), stretched to be linear on [-width, width]."""

    width: float = 1.0

    def __post_init__(self):
        object.__setattr__(self, "width", positive("width", self.width))

    def derivatives(self, v: float) -> tuple[float, float, float, float]:
        """(Omega, Omega', Omega'', Omega''') at v.

        For s = |v| / width: on [0, 1) Omega = s; on [1, 2] Omega = s + (s-1)^4/24;
        beyond 2, with w = s - 2, Omega = 49/24 + 7w/6 + w^2/4 + w^3/6. Odd extension:
        Omega and Omega'' are odd, Omega' and Omega''' even.
        """
        wd = self.width
        s = abs(v) / wd
        if s < 1.0:
            return v, 1.0, 0.0, 0.0
        sgn = 1.0 if v > 0.0 else -1.0
        if s <= 2.0:
            a = s - 1.0
            f, d1, d2, d3 = s + a**4 / 24.0, 1.0 + a**3 / 6.0, 0.5 * a * a, a
        else:
            w = s - 2.0
            f = 49.0 / 24.0 + w * (7.0 / 6.0 + w * (0.25 + w / 6.0))
            d1, d2, d3 = 7.0 / 6.0 + w * (0.5 + 0.5 * w), 0.5 + w, 1.0
        return sgn * wd * f, d1, sgn * d2 / wd, d3 / (wd * wd)

    def __call__(self, v: float) -> float:
        return self.derivatives(v)[0]

    @property
    def v_over_slope_max(self) -> float:
        """M = sup_v |v / Omega'(v)| (finite, as (2.2.53)'s bound needs), in closed form.

        Beyond s = 2, with w = s - 2, s / Omega'(s) = (2 + w)/(7/6 + w/2 + w^2/2), whose
        derivative vanishes at w^2 + 4 w - 1/3 = 0; below s = 2 the ratio increases.
        """
        w = -2.0 + math.sqrt(4.0 + 1.0 / 3.0)
        return self.width * (2.0 + w) / (7.0 / 6.0 + 0.5 * w + 0.5 * w * w)
