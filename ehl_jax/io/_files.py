"""Writing a SimulationResult to disk: ``result.json`` (scalars, settings, versions) and
``result.npz`` (end profiles and time series), and a gradient check to ``gradient.json``.
The simulator core does no I/O; this does.

Every command writes its result folder through ``atomic_dir``: into a temporary sibling,
moved into place only when every file is written, so that a failed or interrupted run leaves
either a complete folder or none (and an earlier complete folder untouched).

JSON has no NaN or infinity: every non-finite number is written as ``null``.
"""

from __future__ import annotations

import contextlib
import importlib.metadata
import json
import os
import platform
import shutil
import tempfile
from pathlib import Path

import numpy as np

from .._results import BOUNCE_FIELDS, SCALAR_FIELDS, SimulationResult
from ._json import _jsonable

__all__ = [
    "SCALAR_FIELDS",
    "atomic_dir",
    "check_out_dir",
    "check_writable_dir",
    "result_to_dict",
    "write_result",
    "write_gradient",
    "bounce_to_dict",
    "write_bounce",
    "config_to_dict",
    "scene_to_dict",
    "scales_to_dict",
    "versions",
]

_SERIES_FIELDS = (
    "times",
    "position",
    "velocity",
    "force",
    "u_center",
    "h_center",
    "h_min",
    "kinetic",
    "elastic",
    "dissipated",
    "film_energy",
    "pressure",
    "gap",
)


def _version(distribution: str, module: str | None = None) -> str | None:
    try:
        return importlib.metadata.version(distribution)
    except importlib.metadata.PackageNotFoundError:
        pass
    if module is not None:
        try:
            return getattr(__import__(module), "__version__", None)
        except ImportError:
            return None
    return None


def versions() -> dict[str, str | None]:
    """Versions of ehl_jax, its numerical stack and Python.

    Returns:
        A dict by package (ehl_jax, jax, jaxlib, diffrax, equinox, numpy, python) of version
        strings, None where not installed.
    """
    return {
        "ehl_jax": _version("ehl-jax", "ehl_jax"),
        "jax": _version("jax", "jax"),
        "jaxlib": _version("jaxlib", "jaxlib"),
        "diffrax": _version("diffrax", "diffrax"),
        "equinox": _version("equinox", "equinox"),
        "numpy": np.__version__,
        "python": platform.python_version(),
    }


def scene_to_dict(scene) -> dict:
    """The fields of a Scene (SI units), the profile as its reference power law's n and k.

    ``scene_to_settings`` keeps the profile itself.

    Args:
        scene (Scene): the physical scene.

    Returns:
        A JSON-ready dict: n, k [m^(n-1)], approach_speed [m/s], mass [kg], e_star [Pa],
        viscosity [Pa s], density [kg/m^3] or None, poisson, body_radius [m] or None.
    """
    names = ("n", "k", "approach_speed", "mass", "e_star", "viscosity", "density", "poisson", "body_radius")
    return {name: _jsonable(getattr(scene, name)) for name in names}


def scales_to_dict(scales) -> dict:
    """Scales in SI units and St (docs/model.md#scales).

    Args:
        scales (Scales): the scene's scales.

    Returns:
        A JSON-ready dict: height H [m], radius L [m], pressure P [Pa], time T [s], stokes,
        printed_height [m], volume H L^2 [m^3], force (pi/2) P L^2 [N].
    """
    names = ("height", "radius", "pressure", "time", "stokes", "printed_height", "volume", "force")
    return {name: _jsonable(getattr(scales, name)) for name in names}


def config_to_dict(grid=None, config=None, scene=None) -> dict:
    """Grid and solver settings of a run (and the scene, if physical), as JSON-ready values.

    Args:
        grid (GridConfig | None): the grid settings.
        config (SolverConfig | None): the solver settings.
        scene (Scene | None): the physical scene.

    Returns:
        A dict with ``grid``, ``solver`` (with the solver's and the adjoint's class names),
        ``scene`` and ``profile`` for those given.
    """
    out: dict = {}
    from ._settings import config_to_settings, grid_to_dict  # noqa: PLC0415

    if grid is not None:
        out["grid"] = grid_to_dict(grid)
    if config is not None:
        out["solver"] = {
            **config_to_settings(config),
            "solver": type(config.solver).__name__,
            "solver_settings": config_to_settings(config)["solver"],
            "adjoint": type(config.adjoint).__name__,
        }
    if scene is not None:
        from ._settings import profile_to_dict  # noqa: PLC0415

        out["scene"] = scene_to_dict(scene)
        out["profile"] = profile_to_dict(scene.profile)
    return out


def result_to_dict(result: SimulationResult, **extra) -> dict:
    """The record of result.json: the scalars of ``result`` and ``extra``, JSON-ready.

    Args:
        result: the run's result.
        **extra: further entries (e.g. wall_s, config, versions).

    Returns:
        A dict: the scalar fields, ok, grid_n, under_resolved and neck_tie (with their messages
        when true), for a physical run the scales, the physical bubble volume, ``si``
        (``result.si().as_dict()``, the end state in SI units) and ``si_units`` (the unit of
        each), the film model when there is one, then ``extra``; non-finite numbers as null.
    """
    out = {name: getattr(result, name) for name in SCALAR_FIELDS}
    out["ok"] = result.ok
    out["grid_n"] = int(np.asarray(result.r).size)
    out["under_resolved"] = result.under_resolved
    if result.under_resolved:
        out["resolution_message"] = result.resolution_message
    out["neck_tie"] = result.neck_tie
    if result.neck_tie:
        out["neck_message"] = result.neck_message
    if result.scales is not None:
        out["scales"] = scales_to_dict(result.scales)
        out["bubble_volume_physical"] = result.bubble_volume_physical
        si = result.si()
        out["si"] = si.as_dict()
        out["si_units"] = si.units()
    if result.film_model is not None:
        out["film_model"] = result.film_model
    out.update(extra)
    return _jsonable(out)


def write_result(result: SimulationResult, out_dir, **extra) -> tuple[Path, Path]:
    """Write ``out_dir/result.json`` and ``out_dir/result.npz`` of a run.

    result.json is ``result_to_dict(result, **extra)``; result.npz holds r, h, p, u at the end and
    the time series: times, position, velocity, force, u_center, h_center, h_min, kinetic,
    elastic, dissipated, film_energy, and pressure and gap of shape (times, cells).

    Args:
        result: the run's result.
        out_dir (str | os.PathLike): the folder (created if missing).
        **extra: further entries of result.json.

    Returns:
        The two paths (result.json, result.npz).
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    json_path = out_dir / "result.json"
    npz_path = out_dir / "result.npz"
    data = result_to_dict(result, **extra)
    json_path.write_text(json.dumps(data, indent=2, allow_nan=False) + "\n")
    arrays = {name: np.asarray(getattr(result, name)) for name in ("r", "h", "p", "u")}
    arrays.update({name: np.asarray(getattr(result.series, name)) for name in _SERIES_FIELDS})
    np.savez(npz_path, **arrays)
    return json_path, npz_path


def bounce_to_dict(result: SimulationResult, **extra) -> dict:
    """The record of a bounce's result.json.

    Args:
        result: a run's result with its ``bounce``.
        **extra: further entries.

    Returns:
        A JSON-ready dict: the bounce's scalars at the top (status, restitution, ... and ``ok``,
        the bounce's and the approach's;
        for a physical scene the minimum pressure also in Pa, and ``si``/``si_units``:
        ``bounce.si()``, the bounce in SI units), the approach's record as ``approach``, then
        ``extra``.

    Raises:
        ValueError: if ``result.bounce`` is None.
    """
    bounce = result.bounce
    if bounce is None:
        raise ValueError("result.bounce is None: run with until='separation' (or a stop time or gap)")
    out = {name: getattr(bounce, name) for name in BOUNCE_FIELDS}
    out["ok"] = bounce.ok and result.ok  # an approach refined to its cap unresolved is not a success
    if bounce.min_pressure_physical is not None:
        out["min_pressure_physical"] = bounce.min_pressure_physical
    si = bounce.si()
    if si is not None:
        out["si"] = si.as_dict()
        out["si_units"] = si.units()
    out["approach"] = result_to_dict(result)
    out.update(extra)
    return _jsonable(out)


def write_bounce(result: SimulationResult, out_dir, **extra) -> tuple[Path, Path]:
    """Write ``out_dir/result.json`` (``bounce_to_dict``) and ``out_dir/result.npz`` of a bounce.

    result.npz holds the approach's arrays as ``write_result`` writes them and the bounce's step
    series as ``bounce_times``, ``bounce_position``, ... ``bounce_dissipated``.

    Args:
        result: a run's result with its ``bounce``.
        out_dir (str | os.PathLike): the folder (created if missing).
        **extra: further entries of result.json.

    Returns:
        The two paths (result.json, result.npz).

    Raises:
        ValueError: if ``result.bounce`` is None.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    data = bounce_to_dict(result, **extra)
    json_path = out_dir / "result.json"
    npz_path = out_dir / "result.npz"
    json_path.write_text(json.dumps(data, indent=2, allow_nan=False) + "\n")
    arrays = {name: np.asarray(getattr(result, name)) for name in ("r", "h", "p", "u")}
    arrays.update({name: np.asarray(getattr(result.series, name)) for name in _SERIES_FIELDS})
    series = result.bounce.series
    arrays.update(
        {f"bounce_{name}": np.asarray(getattr(series, name)) for name in series.__dataclass_fields__}
    )
    np.savez(npz_path, **arrays)
    return json_path, npz_path


def write_gradient(out_dir, data: dict) -> Path:
    """Write ``out_dir/gradient.json``.

    Args:
        out_dir (str | os.PathLike): the folder (created if missing).
        data: objective, value, gradient, ... as built by ``ehl-jax gradient``; made JSON-ready,
            non-finite numbers as null.

    Returns:
        The path.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    json_path = out_dir / "gradient.json"
    json_path.write_text(json.dumps(_jsonable(data), indent=2, allow_nan=False) + "\n")
    return json_path


# --- result folders, written whole or not at all ----------------------------------------------
PARTIAL_PREFIX = "."  # the temporary sibling: .NAME.partial-XXXX next to NAME


def check_writable_dir(path, name: str = "--out") -> Path:
    """A result folder's path, checked before any compute.

    The path is a folder (or does not exist yet) and the nearest existing folder above it (and it,
    if it exists) is writable: a folder is made and removed there to tell.

    Args:
        path (str | os.PathLike): the folder.
        name: the flag or parameter named in messages.

    Returns:
        ``path`` as an absolute Path.

    Raises:
        ValueError: naming ``name``, if ``path`` is empty, is a file, lies below a file, or
            cannot be written.
    """
    if path is None or str(path).strip() == "":
        raise ValueError(f"{name}={path!r}: must be a folder path")
    path = Path(os.path.abspath(os.path.expanduser(str(path))))
    if path.exists() and not path.is_dir():
        raise ValueError(f"{name} {str(path)!r}: exists and is not a folder")
    parent = path.parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise ValueError(f"{name} {str(path)!r}: {str(parent)!r} is a file, not a folder")
    for folder in (parent, path) if path.exists() else (parent,):
        if not os.access(folder, os.W_OK | os.X_OK):
            raise ValueError(f"{name} {str(path)!r}: {str(folder)!r} is not writable")
        _probe(folder, path, name)
    return path


def _probe(folder: Path, path: Path, name: str) -> None:
    """Create and remove an empty folder in ``folder``: os.access says yes to root on a
    read-only or virtual file system (/proc), where only trying tells."""
    try:
        os.rmdir(tempfile.mkdtemp(prefix=f"{PARTIAL_PREFIX}ehl-jax-probe-", dir=folder))
    except OSError as exc:
        raise ValueError(
            f"{name} {str(path)!r}: cannot create a folder in {str(folder)!r} ({exc.strerror or exc})"
        ) from None


def check_out_dir(
    path, name: str = "--out", *, overwrite: bool = False, resumable: tuple[str, ...] = ()
) -> Path:
    """``check_writable_dir``, and a refusal to replace an earlier run; called before any compute.

    Args:
        path (str | os.PathLike): the folder.
        name: the flag or parameter named in messages.
        overwrite: allow a folder that already holds files.
        resumable: entries whose presence means the command continues that run (e.g. a sweep's
            ``sweep.zarr``): such a folder is accepted.

    Returns:
        ``path`` as an absolute Path.

    Raises:
        ValueError: as ``check_writable_dir``; and, naming ``name`` and ``--overwrite``, when
            ``path`` already holds files, unless ``overwrite`` or it holds one of ``resumable``.
    """
    path = check_writable_dir(path, name)
    if overwrite or not path.is_dir():
        return path
    entries = sorted(item.name for item in path.iterdir())
    if entries and not set(entries) & set(resumable):
        shown = ", ".join(entries[:4]) + (", ..." if len(entries) > 4 else "")
        raise ValueError(
            f"{name} {str(path)!r}: holds an earlier run ({shown}); pass --overwrite to replace "
            "its files, or give another folder"
        )
    return path


def _move_into(tmp: Path, out: Path) -> None:
    """The files of ``tmp`` into ``out``: one rename of the folder if ``out`` does not exist;
    into an existing folder, file by file (each os.replace is atomic), keeping its other files."""
    if not out.exists():
        os.replace(tmp, out)
        return
    for item in sorted(tmp.rglob("*")):
        target = out / item.relative_to(tmp)
        if item.is_dir():
            target.mkdir(exist_ok=True)
        else:
            os.replace(item, target)
    shutil.rmtree(tmp, ignore_errors=True)


@contextlib.contextmanager
def atomic_dir(out, name: str = "--out"):
    """``with atomic_dir(out) as tmp: write files into tmp``: the folder appears whole or not at all.

    ``out`` appears (or its files are replaced, its other files kept) only when the block ends
    without an error; on an error or an interrupt the temporary folder is removed and ``out`` is as
    it was. ``tmp`` is a sibling of ``out`` (same file system: the final move is a rename).

    Args:
        out (str | os.PathLike): the result folder.
        name: the flag or parameter named in messages.

    Yields:
        The temporary folder (a Path) to write into.

    Raises:
        ValueError: as ``check_writable_dir``, before the block runs.
    """
    out = check_writable_dir(out, name)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f"{PARTIAL_PREFIX}{out.name}.partial-", dir=out.parent))
    umask = os.umask(0)
    os.umask(umask)
    tmp.chmod(0o777 & ~umask)  # mkdtemp's 0700 would become the folder's
    try:
        yield tmp
        _move_into(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
