"""The optional dependencies of the distributed sweep (the ``sweep`` extra), imported on use."""

from __future__ import annotations

import importlib

__all__ = ["EXTRA", "require", "extra_versions"]

EXTRA = "sweep"
# import name -> distribution name
PACKAGES = {"dask": "dask", "distributed": "distributed", "xarray": "xarray", "zarr": "zarr", "tqdm": "tqdm"}


def require(name: str):
    """Import ``name`` (one of the sweep extra's packages); an ImportError naming the extra when
    it is not installed."""
    try:
        return importlib.import_module(name)
    except ImportError as exc:
        raise ImportError(
            f"the distributed sweep needs {PACKAGES.get(name, name)!r}, which is not installed: "
            f"pip install 'ehl-jax[{EXTRA}]' (or run the vmapped batch: ehl-jax sweep --batch)"
        ) from exc


def extra_versions() -> dict[str, str | None]:
    """Versions of the extra's packages (None where missing), read from the installed metadata."""
    from importlib import metadata

    out = {}
    for dist in PACKAGES.values():
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = None
    return out
