"""How a run ended: one integer code per outcome, with its message (docs/model.md#system).

The code is an ``enum.IntEnum`` so that it can be produced inside compiled code with
``jnp.where`` and read back with ``Status(int(code))``. Only ``rebound`` and ``contact`` are
successes of the approach, ``separated``, ``captured`` and ``stopped`` those of the bounce
(``BOUNCE_SUCCESSES``); every other status comes with NaN observables and its message, never a number that
looks fine.
"""

from __future__ import annotations

import enum

__all__ = ["Status", "STATUS_MESSAGES", "SUCCESSES", "BOUNCE_SUCCESSES"]


class Status(enum.IntEnum):
    """The outcome of a run, one integer code per outcome (docs/model.md#system, events and statuses).

    ``Status(code).message`` says what happened, ``.ok`` whether the approach succeeded.

    Attributes:
        rebound: 0, rebound onset: V reached 0 (a success).
        contact: 1, the minimum gap reached the contact floor before rebound (a success).
        max_steps: 2, ``SolverConfig.max_steps`` reached before rebound.
        failed: 3, the solver failed (step-size collapse below dtmin or an internal error).
        max_time: 4, ``SolverConfig.t_max`` reached before rebound.
        negative_gap: 5, a negative gap appeared in the solution.
        non_finite: 6, a non-finite value appeared in the solution.
        separated: 7, (bounce) the body rose back through its starting gap D(0).
        captured: 8, (bounce) V fell back through 0, or stalled below 0.01 V0, before the body
            left the film.
        stopped: 9, (bounce) stopped at the requested time or gap.
        under_resolved: 10, the grid refinement (``ehl_jax.simulate_refined``) ended with a neck
            narrower than ``NECK_CELLS_MIN`` cells, or a contact whose time or radius moved by
            more than the accuracy between its last two grids, on the finest grid allowed.
    """

    rebound = 0
    contact = 1
    max_steps = 2
    failed = 3
    max_time = 4
    negative_gap = 5
    non_finite = 6
    separated = 7
    captured = 8
    stopped = 9
    under_resolved = 10

    @property
    def message(self) -> str:
        """What happened, in one sentence (``STATUS_MESSAGES``)."""
        return STATUS_MESSAGES[self]

    @property
    def ok(self) -> bool:
        """Whether the approach succeeded: rebound or contact (``SUCCESSES``; a bounce's are
        ``BOUNCE_SUCCESSES``)."""
        return self in SUCCESSES


STATUS_MESSAGES = {
    Status.rebound: "rebound onset: V reached 0",
    Status.contact: "contact: the minimum gap reached the contact floor before rebound",
    Status.max_steps: "max_steps reached before rebound; raise SolverConfig.max_steps (ehl-jax: --max-steps)",
    Status.failed: "the solver failed (step-size collapse below dtmin or an internal error)",
    Status.max_time: "t_max reached before rebound; raise SolverConfig.t_max",
    Status.negative_gap: "a negative gap appeared in the solution",
    Status.non_finite: "a non-finite value appeared in the solution",
    Status.separated: "separated: the body rose back through its starting gap D(0) (e = V / V0 there)",
    Status.captured: (
        "captured: V fell back through 0, or stalled below 0.01 V0, before the body left the film (e = 0)"
    ),
    Status.stopped: "stopped at the requested time or gap (e = V / V0 there)",
    Status.under_resolved: (
        "under-resolved: the finest grid allowed did not resolve the neck or converge the contact"
    ),
}

SUCCESSES = frozenset({Status.rebound, Status.contact})

# how a bounce may end well: it left the film, came back, or reached the requested stop
BOUNCE_SUCCESSES = frozenset({Status.separated, Status.captured, Status.stopped})
