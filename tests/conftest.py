import os

# One BLAS thread: the bundled OpenBLAS's 2-thread default stalls on a loaded 2-core machine.
# Set OPENBLAS_NUM_THREADS before running pytest to change it.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
# the CLIs' persistent compilation cache stays out of the user's home during tests
os.environ.setdefault("EHL_JAX_CACHE_DIR", "off")

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)
# as diffrax and optimistix test: no silent dtype promotion (a float32 or weak-type mix is an error)
jax.config.update("jax_numpy_dtype_promotion", "strict")

import pytest  # noqa: E402

import ehl_jax  # noqa: E402


@pytest.fixture(scope="session")
def default_runs():
    """The four shapes of the paper at St = 1000 on the default configuration, run once."""
    return {n: ehl_jax.simulate_dimensionless(n, 1000.0) for n in (1, 2, 3, 6)}
