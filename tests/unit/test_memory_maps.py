"""The suite's guard against the kernel's memory-map limit (tests/conftest.py
``_bounded_memory_maps``): a compiled program holds memory maps until JAX's caches drop it."""

import gc
import sys

import jax
import pytest

import ehl_jax

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="/proc/self/maps is Linux's")


def _maps() -> int:
    with open("/proc/self/maps") as f:
        return sum(1 for _ in f)


@pytest.mark.slow  # two compiles of the simulation: about 20 s on a shared core
def test_clearing_the_caches_releases_the_maps_of_compiled_simulations():
    """Two simulation programs (16 and 24 cells) add hundreds of maps each (measured 650-700); after
    jax.clear_caches() and a collection most of them are gone (measured 2905 added, 250 left after
    four programs), which is what the conftest guard relies on."""
    jax.clear_caches()
    gc.collect()
    before = _maps()
    for cells in (16, 24):
        ehl_jax.simulate_dimensionless(2.0, 100.0, grid=ehl_jax.GridConfig(n_cells=cells))
    grown = _maps() - before
    jax.clear_caches()
    gc.collect()
    left = _maps() - before
    assert grown > 400, grown
    assert left < 0.3 * grown, (grown, left)
