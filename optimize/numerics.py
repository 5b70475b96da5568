"""The design loop's grid and solver configuration (``numerics``): the cells, the tolerances and
the AD mode of the gradients (below the loop, the outputs and the robustness check, which all
build their runs with it)."""

from __future__ import annotations

import diffrax

import ehl_jax
from ehl_jax._checks import check_count

from ._names import AD_MODES, REVERSE_FROM

__all__ = ["numerics"]


def numerics(
    n_cells: int = 100,
    clustered: bool = True,
    rtol: float | None = None,
    atol: float | None = None,
    mode: str = "forward",
    parameters: int | None = None,
    solver: str | None = None,
    max_steps: int | None = None,
):
    """(GridConfig, SolverConfig) of the design loop; a modest default grid (docs/model.md#design-loop).

    Args:
        n_cells: the grid's cells (an integer >= 16; default 100).
        clustered: the clustered grid (default) or the uniform one.
        rtol: the solver's relative tolerance (None: ``SolverConfig``'s default).
        atol: the solver's absolute tolerance (None: ``SolverConfig``'s default).
        mode: the AD mode of the gradients: "forward" (diffrax ForwardMode: one tangent a design
            parameter), "reverse" (RecursiveCheckpointAdjoint: one backward pass for all) or "auto":
            reverse from ``REVERSE_FROM`` parameters on (``parameters``). Forward mode is the cheaper
            for the 3 power-law parameters, reverse mode for the Bernstein weights
            (docs/benchmarks.md, Design iteration cost).
        parameters: the design parameters, for ``mode="auto"``.
        solver: a name of ``ehl_jax.solver_from_name`` (default Rodas4).
        max_steps: the solver's step limit per solve (an integer >= 1; None: ``SolverConfig``'s
            default).

    Returns:
        (tuple[GridConfig, SolverConfig]): the grid and the solver configuration.

    Raises:
        ValueError: naming the parameter, if ``n_cells`` is not an integer >= 16, ``mode`` is not
            one of ``AD_MODES``, ``solver`` is not a solver's name, or ``max_steps`` is not an
            integer >= 1.
    """
    if not isinstance(n_cells, int) or n_cells < 16:
        raise ValueError(f"n_cells={n_cells!r}: need an integer >= 16")
    if mode not in AD_MODES:
        raise ValueError(f"mode={mode!r}: choose one of {', '.join(AD_MODES)}")
    if mode == "auto":
        mode = "reverse" if parameters is not None and parameters >= REVERSE_FROM else "forward"
    tol = {k: v for k, v in (("rtol", rtol), ("atol", atol)) if v is not None}
    adjoint = diffrax.ForwardMode() if mode == "forward" else diffrax.RecursiveCheckpointAdjoint()
    if solver is not None:
        tol["solver"] = ehl_jax.solver_from_name(solver)
    if max_steps is not None:
        tol["max_steps"] = check_count("max_steps", max_steps)
    config = ehl_jax.SolverConfig(adjoint=adjoint, **tol)
    return ehl_jax.GridConfig(n_cells=n_cells, clustered=clustered), config
