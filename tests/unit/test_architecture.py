"""The shape of the code: imports go only downward through the layers, and the Reynolds
operator's summation-by-parts identity holds for random inputs."""

import ast
import re
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest

import ehl_jax
from ehl_jax._operators.reynolds import dissipation_rate, film_rate

ROOT = Path(__file__).resolve().parents[2]

# Layer of each module or subpackage (lower numbers below); a module may import its own layer or
# lower ones. The subpackages are the families: the runtime around the solve, the solver
# extensions, the physics operators and the discrete model; the entry points sit above them.
LAYERS = {
    0: (
        "ehl_jax._names",
        "ehl_jax._types",
        "ehl_jax._status",
        "ehl_jax._checks",
        "ehl_jax._units",
        "ehl_jax._runtime",
    ),
    1: ("ehl_jax._solver", "ehl_jax._operators"),
    2: ("ehl_jax._model",),
    3: ("ehl_jax._solve",),
    4: ("ehl_jax._bounce",),
    5: ("ehl_jax._results", "ehl_jax._objectives"),
    6: ("ehl_jax._simulate",),
    7: ("ehl_jax._gradients", "ehl_jax._resolution", "ehl_jax._sweep"),
    8: ("ehl_jax._finite_differences", "ehl_jax._sensitivity", "ehl_jax.calibration"),
    9: ("ehl_jax",),
    10: ("ehl_jax.io",),
    11: ("ehl_jax.studies", "ehl_jax.distributed"),
    12: ("ehl_jax.cli",),
    13: ("optimize",),
}


def _layer(module: str) -> int | None:
    best = None
    for layer, prefixes in LAYERS.items():
        for prefix in prefixes:
            # the bare package name is its __init__ only: every core module must be listed
            if module == prefix or (prefix != "ehl_jax" and module.startswith(prefix + ".")):
                if best is None or len(prefix) > best[1]:
                    best = (layer, len(prefix))
    return None if best is None else best[0]


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _imports(path: Path) -> list[str]:
    return _imports_of(path.read_text(), _module_name(path), path.name == "__init__.py")


def _imports_of(source: str, name: str, is_package: bool) -> list[str]:
    """Absolute names of the project modules that a source imports (relative imports resolved)."""
    package = name if is_package else name.rpartition(".")[0]
    out = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out += [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if node.module:  # "from . import _x" imports ehl_jax._x, not ehl_jax itself
                out.append(target)
            out += [f"{target}.{alias.name}" for alias in node.names]
    return [m for m in out if m.split(".")[0] in ("ehl_jax", "optimize")]


def _project_files():
    return sorted(p for pkg in ("ehl_jax", "optimize") for p in (ROOT / pkg).rglob("*.py"))


def test_every_module_has_a_layer():
    unplaced = [_module_name(p) for p in _project_files() if _layer(_module_name(p)) is None]
    assert not unplaced, f"modules without a layer in LAYERS: {unplaced}"


def test_imports_only_go_down():
    upward = []
    for path in _project_files():
        own = _layer(_module_name(path))
        for target in _imports(path):
            layer = _layer(target)
            # "from ehl_jax._x import y" also lists "ehl_jax._x.y", which is no module: skip unknowns
            if layer is not None and layer > own and not _is_parent_package(target, _module_name(path)):
                upward.append(f"{_module_name(path)} (layer {own}) imports {target} (layer {layer})")
    assert not upward, "\n".join(upward)


def _is_parent_package(target: str, module: str) -> bool:
    """Importing a subpackage runs its parents' __init__: ``ehl_jax.io._files`` inside ``ehl_jax.io``."""
    return module.startswith(target + ".") and target.count(".") >= 1


def test_layer_check_catches_an_upward_import():
    """The walk must be able to fail: a core module importing the CLI or the studies is flagged."""
    source = (
        ROOT / "ehl_jax" / "_operators" / "grid.py"
    ).read_text() + "\nfrom ..cli import main\nfrom ehl_jax.studies import baseline\n"
    own = _layer("ehl_jax._operators.grid")
    upward = {m for m in _imports_of(source, "ehl_jax._operators.grid", False) if (_layer(m) or 0) > own}
    assert {"ehl_jax.cli", "ehl_jax.studies"} <= upward


def test_code_map_lists_every_module():
    """docs/code.md names every module of ehl_jax/ and optimize/, and no module that is gone."""
    text = (ROOT / "docs" / "code.md").read_text()
    listed = set(re.findall(r"`((?:ehl_jax|optimize)/[\w/]+\.py)`", text))
    present = {p.relative_to(ROOT).as_posix() for p in _project_files()}
    assert not present - listed, f"modules missing from docs/code.md: {sorted(present - listed)}"
    assert not listed - present, f"docs/code.md lists modules that do not exist: {sorted(listed - present)}"


def test_public_api_is_curated():
    """The package's __all__ names exist and none of them is a private module."""
    for name in ehl_jax.__all__:
        assert hasattr(ehl_jax, name), name
        assert not name.startswith("_")


@pytest.mark.parametrize("seed", range(5))
def test_reynolds_summation_by_parts(seed):
    """4 sum_j w_j p_j dh_j/dt = -(dissipation) for random gaps, pressures and clustered grids
    (docs/model.md#reynolds): the discrete energy identity is exact, to round-off."""
    rng = np.random.default_rng(seed)
    n_cells = int(rng.integers(16, 80))
    grid = ehl_jax.clustered_grid(
        n_cells,
        float(rng.uniform(3, 6)),
        r_rim=float(rng.uniform(0.5, 1.5)),
        rim_width=float(rng.uniform(0.02, 0.2)),
    )
    gap = jnp.asarray(rng.uniform(1e-3, 2.0, n_cells))
    gap_out = jnp.asarray(rng.uniform(1.0, 20.0))
    pressure = jnp.asarray(rng.normal(size=n_cells))
    stokes = jnp.asarray(10.0 ** rng.uniform(1, 5))
    power = 4.0 * jnp.sum(grid.weights * pressure * film_rate(grid, stokes, gap, gap_out, pressure))
    dissipation = dissipation_rate(grid, stokes, gap, gap_out, pressure)
    assert float(dissipation) > 0
    assert float(power) == pytest.approx(-float(dissipation), rel=1e-12)


def _module_imports(path: Path, module: str, modules: set[str]) -> set[str]:
    """The project modules ``module`` imports anywhere (inside functions too, not under
    ``if TYPE_CHECKING``), its own parent packages left out."""
    tree = ast.parse(path.read_text())
    typing_only = {
        id(sub)
        for node in ast.walk(tree)
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test)
        for sub in ast.walk(node)
    }
    package = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]
    out = set()
    for node in ast.walk(tree):
        if id(node) in typing_only or not isinstance(node, (ast.Import, ast.ImportFrom)):
            continue
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        else:
            base = node.module or ""
            if node.level:
                parts = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                base = ".".join(parts + ([node.module] if node.module else []))
            names = [base] + [f"{base}.{a.name}" for a in node.names]
        out |= {n for n in names if n in modules and not module.startswith(n + ".") and n != module}
    return out


def test_no_import_circle():
    """No module reaches itself through imports (lazy ones included): the house has no arrow
    running back up, even inside functions."""
    files = {_module_name(p): p for p in _project_files()}
    graph = {m: _module_imports(p, m, set(files)) for m, p in files.items()}
    circles = []
    for start in graph:
        stack, seen = [(start, (start,))], set()
        while stack:
            node, path = stack.pop()
            for nxt in graph[node]:
                if nxt == start:
                    circles.append(" -> ".join((*path, start)))
                elif nxt not in seen:
                    seen.add(nxt)
                    stack.append((nxt, (*path, nxt)))
    assert not circles, "\n".join(sorted(set(circles))[:20])
