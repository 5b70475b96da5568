"""Physical scales of a scene and the dimensionless groups (physics.md sections 1 and 3).

The solver convention (which produced the paper's numbers):

    H  = (m V0^2 / (E* k^(1/n)))^(n/(2n+1))     so that E* L H^2 = m V0^2
    L  = (k H)^(1/n)                            f(L) = H/2
    P  = (2 E*/pi) H / L
    T  = H / V0
    St = m V0 H^2 / (6 pi eta L^4)

The paper prints H_printed = delta_max = A_n^(n/(2n+1)) H. SI units throughout.
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp

from ._types import Scalar
from .dry_contact import printed_height_factor

__all__ = ["Scene", "Scales", "scales", "quasi_static_phi"]


class Scene(eqx.Module):
    """A physical scene, SI units.

    n: profile exponent of f(r) = r^n / (2k); k: profile constant [m^(n-1)];
    approach_speed V0 [m/s]; mass m [kg]; e_star E* = E/(1 - nu^2) [Pa];
    viscosity eta [Pa s]; optional density rho [kg/m^3] and Poisson ratio nu of the solid,
    used only for the quasi-static check phi.
    """

    n: Scalar
    k: Scalar
    approach_speed: Scalar
    mass: Scalar
    e_star: Scalar
    viscosity: Scalar
    density: Scalar | None = None
    poisson: float = 0.5


class Scales(eqx.Module):
    """Characteristic height H, radius L, pressure P, time T [SI] and Stokes number."""

    height: Scalar
    radius: Scalar
    pressure: Scalar
    time: Scalar
    stokes: Scalar
    printed_height: Scalar

    @property
    def volume(self) -> Scalar:
        """H L^2, the unit of the bubble volume."""
        return self.height * self.radius**2

    @property
    def force(self) -> Scalar:
        """Newtons per unit of the solver's force F = 4 int p r dr: 2 pi int p r dr = (pi/2) P L^2 F."""
        return 0.5 * jnp.pi * self.pressure * self.radius**2


def scales(scene: Scene) -> Scales:
    n = jnp.asarray(scene.n)
    height = (scene.mass * scene.approach_speed**2 / (scene.e_star * scene.k ** (1 / n))) ** (n / (2 * n + 1))
    radius = (scene.k * height) ** (1 / n)
    pressure = (2 * scene.e_star / jnp.pi) * height / radius
    time = height / scene.approach_speed
    stokes = scene.mass * scene.approach_speed * height**2 / (6 * jnp.pi * scene.viscosity * radius**4)
    printed = printed_height_factor(n) ** (n / (2 * n + 1)) * height
    return Scales(height, radius, pressure, time, stokes, printed)


def quasi_static_phi(scene: Scene) -> Scalar:
    """Bilotto's phi = (V0 / c_s) / delta_in (physics.md section 1); needs the density.

    c_s = sqrt(G / rho), G = E / (2 (1 + nu)), E = E* (1 - nu^2);
    delta_in = (12 eta / (rho V0 R))^(1/3) with R = L^2 / H.
    """
    if scene.density is None:
        raise ValueError("density: needed for phi; give the solid's density in kg/m^3")
    sc = scales(scene)
    young = scene.e_star * (1 - scene.poisson**2)
    shear = young / (2 * (1 + scene.poisson))
    wave_speed = jnp.sqrt(shear / scene.density)
    radius_of_curvature = sc.radius**2 / sc.height
    delta_in = (12 * scene.viscosity / (scene.density * scene.approach_speed * radius_of_curvature)) ** (1 / 3)
    return (scene.approach_speed / wave_speed) / delta_in
