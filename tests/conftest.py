import gc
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
from hypothesis import HealthCheck, settings  # noqa: E402

import ehl_jax  # noqa: E402

# Property tests (tests/*/test_properties*.py): a fixed, derandomised profile, so that CI tries the
# same inputs every run; no example database; no deadline (the first example of a solver test
# pays the JIT compile). Each test sets its own max_examples; their slow twins (pytest -m slow)
# run under "slow", with more. HYPOTHESIS_PROFILE=slow makes every property test use that one.
_COMMON = dict(
    derandomize=True,
    database=None,
    deadline=None,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
settings.register_profile("ci", **_COMMON)
settings.register_profile("slow", **{**_COMMON, "derandomize": False})
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


@pytest.fixture(scope="session")
def default_runs():
    """The four shapes of the paper at St = 1000 on the default configuration, run once."""
    return {n: ehl_jax.simulate_dimensionless(n, 1000.0) for n in (1, 2, 3, 6)}


def _count_lines(path) -> int | None:
    try:
        with open(path) as f:
            return sum(1 for _ in f)
    except OSError:  # not Linux
        return None


def _max_map_count() -> int:
    try:
        with open("/proc/sys/vm/max_map_count") as f:
            return int(f.read())
    except (OSError, ValueError):
        return 65530


_MAP_LIMIT = _max_map_count()


@pytest.fixture(autouse=True)
def _bounded_memory_maps():
    """Drop JAX's compiled programs when the process holds half the kernel's memory-map limit.

    Every compiled XLA CPU program keeps its code in memory maps (measured: 650-700 maps per
    compiled simulation program), which stay while JAX caches the program; at vm.max_map_count
    (65530 by default) the next compilation's mmap fails and XLA aborts the process (the slow suite
    in one process died so after about 50 tests). Clearing the caches (jax.clear_caches) frees the
    maps (3327 to 672 after four programs); programs compile again where needed."""
    yield
    count = _count_lines("/proc/self/maps")
    if count is not None and count > _MAP_LIMIT // 2:
        jax.clear_caches()
        gc.collect()
