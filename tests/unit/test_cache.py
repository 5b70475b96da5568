"""The persistent compilation cache of the command lines (ehl_jax/_runtime/cache.py) and their fast start.

The CLI runs are subprocesses (a fresh process is the point), each with its own cache folder
under tmp_path; the file cache's own checks run in a fresh process too.
"""

from __future__ import annotations

import ast
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import ehl_jax
from ehl_jax._runtime import cache as _cache

ROOT = Path(__file__).resolve().parents[2]
# --no-refine: one grid compiled (the default would refine this 32-cell neck of 9 cells)
RUN = ["-m", "ehl_jax.cli", "simulate", "--no-refine", "--n", "2", "--stokes", "1000", "--grid", "32"]
WARNING = "compilation cache:"


def _env(cache) -> dict:
    env = dict(os.environ)
    env[_cache.ENV_VAR] = str(cache)
    env.pop("EQX_ON_ERROR", None)  # the command line's own choice
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH")]))
    return env


def _simulate(cache, out):
    proc = subprocess.run(
        [sys.executable, *RUN, "--out", str(out)],
        env=_env(cache),
        capture_output=True,
        text=True,
        timeout=300,
        cwd=ROOT,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return proc


def _numbers(out: Path) -> dict:
    data = json.loads((out / "result.json").read_text())
    data.pop("wall_s")
    return data


def _assert_same(a: Path, b: Path) -> None:
    assert _numbers(a) == _numbers(b)  # exact: every float compares bit for bit through its repr
    with np.load(a / "result.npz") as x, np.load(b / "result.npz") as y:
        assert sorted(x.files) == sorted(y.files)
        for name in x.files:
            assert x[name].tobytes() == y[name].tobytes(), name


def _entries(folder: Path) -> set[str]:
    return {p.name for p in folder.glob("*.xla")}


def _exported(folder: Path) -> set[str]:
    return {p.name for p in folder.glob("*.exp")}


@pytest.fixture(scope="module")
def cold(tmp_path_factory):
    """One cold run into an empty cache folder: (cache folder, output folder)."""
    root = tmp_path_factory.mktemp("cold")
    cache, out = root / "cache", root / "out"
    proc = _simulate(cache, out)
    assert WARNING not in proc.stderr
    assert _entries(cache), "the cold run wrote no cache entry"
    assert len(_exported(cache)) == 2, "the cold run did not export the solve and the result values"
    return cache, out


def test_warm_run_is_bit_identical_and_writes_nothing(cold, tmp_path):
    cache, out = cold
    before = _entries(cache)
    proc = _simulate(cache, tmp_path / "warm")
    assert WARNING not in proc.stderr
    _assert_same(out, tmp_path / "warm")
    assert _entries(cache) == before  # every compiled program came from the cache
    assert len(_exported(cache)) == 2  # and every exported one


def test_exported_path_is_bit_identical_to_the_traced_path(cold, tmp_path):
    """The cold run went through the exported programs; --no-cache traces as without a cache."""
    proc = subprocess.run(
        [sys.executable, *RUN, "--no-cache", "--out", str(tmp_path / "traced")],
        env=_env(tmp_path / "unused"),
        capture_output=True,
        text=True,
        timeout=300,
        cwd=ROOT,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    _assert_same(cold[1], tmp_path / "traced")


def test_corrupt_exported_program_traces_with_one_warning(cold, tmp_path):
    cache = tmp_path / "cache"
    shutil.copytree(cold[0], cache)
    rng = np.random.default_rng(1)
    torn = sorted(cache.glob("*.exp"))
    torn[0].write_bytes(torn[0].read_bytes()[:-100])  # truncated: the checksum fails
    data = bytearray(torn[1].read_bytes())
    data[len(data) // 2] ^= 0xFF  # one flipped byte
    torn[1].write_bytes(bytes(data))
    (cache / "junk.exp").write_bytes(rng.bytes(100))
    proc = _simulate(cache, tmp_path / "out")
    assert proc.stderr.count(WARNING) == 1 and "corrupt exported program" in proc.stderr, proc.stderr
    _assert_same(cold[1], tmp_path / "out")
    # exported again and rewritten whole; no temporary file left behind
    assert all(p.read_bytes() == (cold[0] / p.name).read_bytes() for p in torn)
    assert not list(cache.glob(".tmp-*"))


def test_corrupt_cache_recompiles_with_one_warning(cold, tmp_path):
    cache = tmp_path / "cache"
    shutil.copytree(cold[0], cache)
    rng = np.random.default_rng(0)
    for entry in cache.glob("*.xla"):  # half truncated, half garbage
        data = entry.read_bytes()
        entry.write_bytes(data[: len(data) // 2] if rng.random() < 0.5 else rng.bytes(len(data)))
    (cache / "garbage.bin").write_bytes(rng.bytes(1000))
    (cache / "junk.xla").write_bytes(b"not an entry")
    (cache / "a-folder.xla").mkdir()
    proc = _simulate(cache, tmp_path / "out")
    assert proc.stderr.count(WARNING) == 1, proc.stderr
    _assert_same(cold[1], tmp_path / "out")
    # the recompiled programs were written back, whole: the next run warns no more (entries
    # only the cold run's tracing used stay as the test left them)
    proc = _simulate(cache, tmp_path / "again")
    assert WARNING not in proc.stderr, proc.stderr


def test_unusable_cache_folder_warns_once(tmp_path):
    """A cache path that is a file: one warning, and the command goes on (here to its own check
    of --grid, which fails fast after the cache was set up)."""
    not_a_folder = tmp_path / "file"
    not_a_folder.write_text("x")
    proc = subprocess.run(
        [sys.executable, *RUN[:-1], "8", "--out", str(tmp_path / "out")],
        env=_env(not_a_folder),
        capture_output=True,
        text=True,
        timeout=120,
        cwd=ROOT,
    )
    assert proc.returncode == 2 and "--grid=8" in proc.stderr, proc.stderr
    assert proc.stderr.count(WARNING) == 1, proc.stderr


@pytest.mark.skipif(
    os.name != "posix" or os.geteuid() == 0, reason="needs POSIX permissions (root ignores them)"
)
def test_read_only_cache_folder_reads_and_does_not_write(cold, tmp_path):
    cache = tmp_path / "cache"
    shutil.copytree(cold[0], cache)
    entries = _entries(cache)
    (cache / next(iter(entries))).unlink()  # one miss to (not) write
    os.chmod(cache, 0o555)
    try:
        proc = _simulate(cache, tmp_path / "out")
    finally:
        os.chmod(cache, 0o755)
    assert WARNING not in proc.stderr
    assert len(_entries(cache)) == len(entries) - 1
    _assert_same(cold[1], tmp_path / "out")


# ---- the file cache itself, in a fresh process: JAX memoises whether a persistent cache is in
# use, so turning one on inside the test process would leave it on for every later test

_FILE_CACHE_CHECKS = """
import os, sys, warnings
from pathlib import Path
from unittest import mock
import numpy as np
import jax, jax.numpy as jnp
import ehl_jax
from ehl_jax._runtime import cache as _cache
ehl_jax.enable_float64()

def fresh(k=3):
    return float(jax.jit(lambda x: jnp.sin(x) * k + 1.0)(jnp.float64(0.5)))

folder = ehl_jax.enable_compilation_cache(Path(sys.argv[1]))
assert folder == Path(sys.argv[1]).absolute()
value = fresh()
cache = _cache._state["cache"]
assert cache.writes >= 1 and len(list(folder.glob("*.xla"))) == cache.writes
fresh()
assert cache.hits >= 1
for entry in folder.glob("*.xla"):
    entry.write_bytes(b"EHLJAXC1" + b"\\0" * 40)
with warnings.catch_warnings(record=True) as record:
    warnings.simplefilter("always")
    assert fresh() == value and fresh() == value
assert len([w for w in record if "corrupt entry" in str(w.message)]) == 1, record
with mock.patch.object(_cache.os, "access", lambda path, mode: not mode & os.W_OK):
    ehl_jax.enable_compilation_cache(folder)
    before = {p: p.read_bytes() for p in folder.glob("*.xla")}
    assert fresh() == value and _cache._state["cache"].hits == 1
    assert abs(fresh(k=5) - (np.sin(0.5) * 5 + 1.0)) < 1e-15  # a miss, not written
    assert {p: p.read_bytes() for p in folder.glob("*.xla")} == before
print("ok")
"""


def test_file_cache_hits_survives_corruption_and_read_only(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-c", _FILE_CACHE_CHECKS, str(tmp_path / "c")],
        env=_env("off"),
        capture_output=True,
        text=True,
        timeout=300,
        cwd=ROOT,
    )
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stdout + proc.stderr


_EXPORT_CHECKS = """
import sys, warnings
from pathlib import Path
import equinox as eqx, jax, jax.numpy as jnp, numpy as np
import ehl_jax
from ehl_jax._runtime import cache as _cache
from ehl_jax._runtime import export as _aot
ehl_jax.enable_float64()

folder = ehl_jax.enable_compilation_cache(Path(sys.argv[1]), exported=True)

class Out(eqx.Module):
    y: jax.Array
    z: jax.Array

_aot.register_output(Out, lambda: Out(0.0, 0.0))

@eqx.filter_jit
def f(x, scale, k):
    return Out(jnp.sin(x) * scale + k, jnp.linalg.solve(jnp.eye(3) + x[:3, None] * x[None, :3], x[:3]))

def files():
    return sorted(p.name for p in folder.glob("*.exp"))

x = jnp.linspace(0.0, 1.0, 5)
ref = f(x, jnp.float64(2.0), 3)
out = _aot.call("f", f, x, jnp.float64(2.0), 3)
assert isinstance(out, Out) and all(np.asarray(a).tobytes() == np.asarray(b).tobytes()
                                    for a, b in zip(jax.tree.leaves(out), jax.tree.leaves(ref)))
assert _aot.stats()["exported"] == 1 and len(files()) == 1
first = files()
# a new process: the artefact is loaded, not exported again
_aot._memo.clear()
again = _aot.call("f", f, x, jnp.float64(5.0), 3)  # a new array value: the same program
assert _aot.stats() == {"exported": 1, "loaded": 1, "traced": 0} and files() == first
assert np.array_equal(again.y, f(x, jnp.float64(5.0), 3).y)
# a mismatched key is never used: another shape, another static value, another source
_aot.call("f", f, jnp.linspace(0.0, 1.0, 6), jnp.float64(2.0), 3)
_aot.call("f", f, x, jnp.float64(2.0), 4)
_aot._memo.clear(); _aot._source[:] = ["another ehl_jax"]
_aot.call("f", f, x, jnp.float64(2.0), 3)
assert _aot.stats()["exported"] == 4 and _aot.stats()["loaded"] == 1 and len(files()) == 4
# not exported: a static leaf without a stable text, a call under jit
before = _aot.stats()["traced"]
assert np.array_equal(jax.jit(lambda v: _aot.call("f", f, v, jnp.float64(2.0), 3).y)(x), ref.y)
g = eqx.filter_jit(lambda x, fn: x * fn(2.0))
assert np.array_equal(_aot.call("g", g, x, lambda v: v + 1.0), x * 3.0)
assert _aot.stats()["traced"] == before + 1 and len(files()) == 4
# a corrupt artefact: one warning, traced and rewritten
_aot._memo.clear(); _aot._source[:] = []
path = folder / first[0]
path.write_bytes(path.read_bytes()[:-1] + b"x")
with warnings.catch_warnings(record=True) as record:
    warnings.simplefilter("always")
    out = _aot.call("f", f, x, jnp.float64(2.0), 3)
    _aot._memo.clear()
    _aot.call("f", f, x, jnp.float64(2.0), 3)
assert [str(w.message).count("corrupt exported program") for w in record] == [1], record
assert np.asarray(out.y).tobytes() == np.asarray(ref.y).tobytes()
assert not list(folder.glob(".tmp-*"))
print("ok")
"""


def test_exported_programs_keys_corruption_and_fallback(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-c", _EXPORT_CHECKS, str(tmp_path / "c")],
        env=_env("off"),
        capture_output=True,
        text=True,
        timeout=300,
        cwd=ROOT,
    )
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stdout + proc.stderr


def test_cache_folder_from_environment(monkeypatch, tmp_path):
    monkeypatch.setenv(_cache.ENV_VAR, "off")
    assert _cache.cache_dir_from_env() is None
    assert _cache.prepare_cli() is None
    monkeypatch.setenv(_cache.ENV_VAR, str(tmp_path / "mine"))
    assert _cache.cache_dir_from_env() == tmp_path / "mine"
    monkeypatch.delenv(_cache.ENV_VAR)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    import jax
    import jaxlib

    name = f"jax-{ehl_jax.__version__}-{jax.__version__}-{jaxlib.__version__}"
    assert _cache.cache_dir_from_env() == tmp_path / "ehl-jax" / name


# ---- fast start: the parsers need no JAX


_LOAD_ALONE = """
import importlib, sys
for name in ("ehl_jax.cli._main", "optimize.cli"):
    module = importlib.import_module(name)
    module.build_parser().format_help()
    if name == "ehl_jax.cli._main":
        for command in ("simulate", "bounce", "gradient", "sweep", "reproduce", "warmup"):
            try:
                module.build_parser().parse_args([command, "--help"])
            except SystemExit:
                pass
heavy = sorted(m for m in ("jax", "jaxlib", "equinox", "diffrax", "numpy", "matplotlib") if m in sys.modules)
assert not heavy, heavy
"""


def test_cli_modules_build_their_parsers_without_jax():
    """The CLI modules (every command's module, the shared layers, the package inits they pass
    through) import only the standard library at module level."""
    proc = subprocess.run(
        [sys.executable, "-c", _LOAD_ALONE], capture_output=True, text=True, timeout=60, cwd=ROOT
    )
    assert proc.returncode == 0, proc.stderr


def _package_init_imports_jax(path: Path) -> bool:
    return any(
        isinstance(node, ast.Import) and any(a.name.split(".")[0] == "jax" for a in node.names)
        for node in ast.parse(path.read_text()).body
    )


@pytest.mark.xfail(
    _package_init_imports_jax(ROOT / "ehl_jax" / "__init__.py")
    or _package_init_imports_jax(ROOT / "optimize" / "__init__.py"),
    reason="the package inits import JAX eagerly (ehl_jax/__init__.py, optimize/__init__.py)",
    strict=False,
)
@pytest.mark.parametrize("module", ["ehl_jax.cli", "optimize.cli"])
def test_help_does_not_import_jax(module):
    code = (
        f"import sys; from {module} import main; code = main(['--help']); "
        "assert code == 0; assert 'jax' not in sys.modules, 'jax imported'"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-2000:]


def test_warmup_warms_the_bounce_and_reports_the_folder(tmp_path):
    cache = tmp_path / "cache"
    proc = subprocess.run(
        [sys.executable, "-m", "ehl_jax.cli", "warmup", "--grid", "32", "--only", "bounce"],
        env=_env(cache),
        capture_output=True,
        text=True,
        timeout=600,
        cwd=ROOT,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert str(cache.absolute()) in proc.stdout and "exported programs" in proc.stdout, proc.stdout
    # each step said as it starts (index of total), then with its time
    started = re.search(r"\[1/1\] bounce --grid 32 +started\n", proc.stdout)
    done = re.search(r"\[1/1\] bounce --grid 32 +done in \d+\.\d s\n", proc.stdout)
    assert started and done and started.end() <= done.start(), proc.stdout
    before = _entries(cache), _exported(cache)
    assert before[0] and len(before[1]) == 3  # the bounce, the approach's result values, the bounce's
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "ehl_jax.cli",
            "bounce",
            "--n",
            "3",
            "--stokes",
            "500",
            "--grid",
            "32",
            "--no-refine",  # the warmed grid alone (a refined grid would compile anew)
            "--out",
            str(tmp_path / "out"),
        ],
        env=_env(cache),
        capture_output=True,
        text=True,
        timeout=300,
        cwd=ROOT,
    )
    assert run.returncode == 0 and WARNING not in run.stderr, run.stdout + run.stderr
    assert (_entries(cache), _exported(cache)) == before  # nothing traced or compiled anew
