"""Analytic and independent references used by the tests (one place, no inline constants)."""

import math

import numpy as np
from scipy import integrate, special


def hertz_displacement_inside(r):
    """Displacement of the Hertz pressure sqrt(1 - r^2) inside r < 1 (solver units)."""
    return (2.0 - np.asarray(r) ** 2) / 2.0


def disk_center_displacement(a):
    """u(0) of unit pressure on the disk r < a: (4/pi) int_0^a ds = 4 a / pi."""
    return 4.0 * a / math.pi


def disk_far_field(r, a):
    """U(r; a) ~ 2 a^2 / (pi r) for r >> a (point load of magnitude pi a^2)."""
    return 2.0 * a**2 / (math.pi * r)


def boussinesq_quadrature(r, pressure, s_max, breakpoints=()):
    """u(r) = (8/pi^2) int_0^s_max p(s) s/(r+s) K(4 r s/(r+s)^2) ds by adaptive quadrature.

    Independent of the closed-form disk displacement used by the kernel."""

    def integrand(s):
        m = 4 * r * s / (r + s) ** 2
        return pressure(s) * s / (r + s) * special.ellipk(min(m, 1 - 1e-16))

    points = sorted(p for p in (r, *breakpoints) if 0 < p < s_max)
    value, _ = integrate.quad(integrand, 0.0, s_max, points=points or None, limit=400)
    return 8.0 / math.pi**2 * value


STRETCH_FACTORS = {1: math.pi / 2, 2: 2.0, 3: 3 * math.pi / 4, 6: 16 / 5}
DELTA_MAX_PARABOLA = 0.9745  # docs/model.md section 6, (15/16)^(2/5) to 4 digits
A_PARABOLA = 15 / 16


def dry_impact_by_ode(n, force_constant):
    """Integrate the dry impact delta'' = -C delta^((n+1)/n), delta(0) = 0, delta'(0) = 1,
    to maximum compression: returns (delta_max, time). Independent of the closed forms."""

    def rhs(t, y):
        return [y[1], -force_constant * max(y[0], 0.0) ** ((n + 1) / n)]

    def turn(t, y):
        return y[1]

    turn.terminal = True
    turn.direction = -1
    sol = integrate.solve_ivp(rhs, (0, 10), [0.0, 1.0], events=turn, rtol=1e-11, atol=1e-13)
    return sol.y_events[0][0][0], sol.t_events[0][0]
