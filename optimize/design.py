"""Design spaces: the map from unconstrained optimiser variables to a tip profile.

``PowerLawDesign`` is f(r) = r^n / (2k) (SI: k in m^(n-1)) with the approach speed V0 as a
third possible design variable. Each of n, k, V0 is free or fixed; the bounds are kept by
reparameterisation, so that any unconstrained vector theta maps to an admissible design:

    n  = n_lo + (n_hi - n_lo) sigmoid(z_n)       (default [1, 16], the simulator's range)
    k  = exp(z_k),   V0 = exp(z_V)

With ``normalise=R`` (the paper's normalisation, docs/model.md section 7) every profile passes
through z = R/10 at r = R/sqrt(5): k(n) = 5^(1 - n/2) R^(n-1), so k follows n and is not free.

The map theta -> (n, k, approach_speed) is a small jax function; the loop differentiates it
with jax.vjp and chains it with the simulator's gradient in (n, k, approach_speed).
"""

from __future__ import annotations

import abc
import math

import equinox as eqx
import jax
import jax.numpy as jnp

from ehl_jax import normalised_k

__all__ = ["AbstractDesign", "PowerLawDesign", "normalised_k", "PHYSICAL_NAMES"]

# names of the physical design values, as the Scene and ehl_jax.value_and_grad spell them
PHYSICAL_NAMES = ("n", "k", "approach_speed")
_ALIASES = {"V0": "approach_speed", "V": "approach_speed", "approach_speed": "approach_speed", "n": "n", "k": "k"}
# keep the initial point this far inside the n bounds (the sigmoid reaches them only at infinity)
_BOUND_MARGIN = 1e-6


def _canonical(name: str) -> str:
    try:
        return _ALIASES[name]
    except KeyError:
        raise ValueError(f"vary={name!r}: allowed are n, k, V0") from None


class AbstractDesign(eqx.Module):
    """A design space: unconstrained optimiser variables theta (a dict of arrays) <-> a scene.

    ``names``: the free physical names; ``initial(scene)``: theta of a scene; ``to_physical``:
    theta -> physical values (jax, differentiable); ``scene(theta, scene)``: the scene of a
    design; ``wrt()``: the parameters whose simulator gradient the chain rule needs;
    ``chain``: d J / d theta from d J / d(physical); ``at_bound``: a note when a bound is active;
    ``profile``: f(r) [m] of a physical design; ``to_dict``/``from_dict``: its settings.
    """

    @abc.abstractmethod
    def to_physical(self, theta: dict, scene) -> dict: ...

    @abc.abstractmethod
    def initial(self, scene) -> dict: ...

    @abc.abstractmethod
    def physical_scene(self, physical: dict, scene):
        """The scene (material and V0 of ``scene``) of the physical design values."""

    def scene(self, theta: dict, scene):
        """The scene of theta (python floats)."""
        return self.physical_scene({k: float(v) for k, v in self.to_physical(theta, scene).items()}, scene)

    @abc.abstractmethod
    def wrt(self) -> tuple[str, ...]: ...

    @abc.abstractmethod
    def chain(self, theta: dict, scene, physical_grad: dict) -> dict: ...

    @abc.abstractmethod
    def at_bound(self, params: dict) -> str: ...

    @abc.abstractmethod
    def profile(self, physical: dict, r): ...

    @abc.abstractmethod
    def to_dict(self) -> dict: ...


def design_from_dict(data: dict) -> AbstractDesign:
    """The design of a saved ``to_dict``."""
    family = data.get("family", "power_law")
    if family == "power_law":
        return PowerLawDesign.from_dict(data)
    if family == "two_power":
        from .family import TwoPowerDesign  # noqa: PLC0415 (family imports this module)

        return TwoPowerDesign.from_dict(data)
    raise ValueError(f"design family={family!r}: allowed are power_law, two_power")


class PowerLawDesign(AbstractDesign):
    """f(r) = r^n/(2k) with n, k, V0 each free (in ``vary``) or fixed at the scene's value.

    vary: names among "n", "k", "V0" (alias "approach_speed"). normalise: a radius R [m]; k
    then follows n (k(n) = 5^(1 - n/2) R^(n-1)) and may not be varied. n_bounds: (lo, hi) inside
    [1, 16]. Initial values come from the scene handed to ``initial``.
    """

    vary: tuple[str, ...] = eqx.field(static=True, default=("n",))
    normalise: float | None = eqx.field(static=True, default=None)
    n_bounds: tuple[float, float] = eqx.field(static=True, default=(1.0, 16.0))

    def __check_init__(self):
        names = tuple(_canonical(v) for v in self.vary)
        if not names:
            raise ValueError("vary: give at least one of n, k, V0")
        if len(set(names)) != len(names):
            raise ValueError(f"vary={self.vary!r}: a name appears twice")
        if self.normalise is not None:
            if not (isinstance(self.normalise, (int, float)) and math.isfinite(self.normalise) and self.normalise > 0):
                raise ValueError(f"normalise={self.normalise!r}: the radius R must be a positive number [m]")
            if "k" in names:
                raise ValueError("vary k with normalise: under the normalisation k follows n and is not free")
        lo, hi = self.n_bounds
        if not (1.0 <= lo < hi <= 16.0):
            raise ValueError(f"n_bounds={self.n_bounds!r}: need 1 <= lo < hi <= 16")

    @property
    def names(self) -> tuple[str, ...]:  # type: ignore[override]
        """The free physical names (canonical: n, k, approach_speed), in a fixed order."""
        chosen = {_canonical(v) for v in self.vary}
        return tuple(name for name in PHYSICAL_NAMES if name in chosen)

    def bounds(self) -> dict[str, tuple[float, float]]:
        lo, hi = self.n_bounds
        return {"n": (lo, hi), "k": (0.0, math.inf), "approach_speed": (0.0, math.inf)}

    # --- the map and its inverse -------------------------------------------------------
    def to_physical(self, theta: dict, scene) -> dict:
        """(n, k, approach_speed) of the unconstrained theta (a dict by free name); jax."""
        lo, hi = self.n_bounds
        n = lo + (hi - lo) * jax.nn.sigmoid(theta["n"]) if "n" in theta else jnp.asarray(scene.n, jnp.float64)
        if self.normalise is not None:
            k = normalised_k(n, self.normalise)
        elif "k" in theta:
            k = jnp.exp(theta["k"])
        else:
            k = jnp.asarray(scene.k, jnp.float64)
        v = jnp.exp(theta["approach_speed"]) if "approach_speed" in theta else jnp.asarray(scene.approach_speed, jnp.float64)
        return {"n": n, "k": k, "approach_speed": v}

    def initial(self, scene) -> dict:
        """theta of the scene's (n, k, V0); n is pulled inside its bounds by a hair."""
        lo, hi = self.n_bounds
        theta = {}
        for name in self.names:
            if name == "n":
                s = (float(scene.n) - lo) / (hi - lo)
                s = min(max(s, _BOUND_MARGIN), 1.0 - _BOUND_MARGIN)
                theta["n"] = math.log(s / (1.0 - s))
            else:
                value = float(getattr(scene, name))
                if not value > 0:
                    raise ValueError(f"{name}={value!r}: must be > 0")
                theta[name] = math.log(value)
        return {k: jnp.asarray(v, jnp.float64) for k, v in theta.items()}

    def physical_scene(self, values: dict, scene):
        """The scene with the design's (n, k, approach_speed) put in."""
        return eqx.tree_at(lambda s: (s.profile.n, s.profile.k, s.approach_speed), scene,
                           (values["n"], values["k"], values["approach_speed"]))

    def at_bound(self, params: dict) -> str:
        lo, hi = self.n_bounds
        if "n" in self.names:
            if params["n"] - lo < 1e-3 * (hi - lo):
                return f"; n at its lower bound {lo:g}"
            if hi - params["n"] < 1e-3 * (hi - lo):
                return f"; n at its upper bound {hi:g}"
        return ""

    def wrt(self) -> tuple[str, ...]:
        """Physical fields whose simulator gradient the chain rule needs."""
        out = []
        if "n" in self.names:
            out.append("n")
            if self.normalise is not None:
                out.append("k")
        if "k" in self.names:
            out.append("k")
        if "approach_speed" in self.names:
            out.append("approach_speed")
        return tuple(out)

    def chain(self, theta: dict, scene, physical_grad: dict) -> dict:
        """d objective / d theta from d objective / d (n, k, approach_speed)."""
        _, vjp = jax.vjp(lambda t: self.to_physical(t, scene), theta)
        cot = {name: jnp.asarray(physical_grad.get(name, 0.0), jnp.float64) for name in PHYSICAL_NAMES}
        (grad,) = vjp(cot)
        return grad

    def profile(self, physical: dict, r):
        """f(r) [m] of the physical design at radii r [m] (numpy or jax)."""
        return r ** physical["n"] / (2.0 * physical["k"])

    def to_dict(self) -> dict:
        return {"family": "power_law", "vary": list(self.names), "normalise": self.normalise, "n_bounds": list(self.n_bounds)}

    @classmethod
    def from_dict(cls, data: dict) -> "PowerLawDesign":
        return cls(vary=tuple(data["vary"]), normalise=data.get("normalise"), n_bounds=tuple(data.get("n_bounds", (1.0, 16.0))))
