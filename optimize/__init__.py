"""optimize: gradient-based search for contact-maximising tip shapes with ehl_jax.

    import optimize, ehl_jax
    scene = optimize.default_scene(n=4.0)
    history = optimize.run(optimize.PowerLawDesign(vary=("n",), normalise=7.1e-3),
                           optimize.bubble(), scene, "adam", steps=20, out="runs/opt")

Design spaces (design.py), objectives (objectives.py, minimised), the loop (loop.py), the
command line ``ehl-optimize`` (cli.py).
"""

import ehl_jax  # noqa: F401  (float64, BLAS threads)

from .design import PowerLawDesign, normalised_k
from .design import AbstractDesign
from .family import TwoPowerDesign, value_and_grad_family
from .loop import History, make_optimizer, numerics, resume, run
from .objectives import Evaluation, Objective, bubble, combined, contact, from_name
from .scene import default_scene, soft_scene

__all__ = [
    "Evaluation",
    "AbstractDesign",
    "TwoPowerDesign",
    "value_and_grad_family",
    "History",
    "Objective",
    "PowerLawDesign",
    "bubble",
    "combined",
    "contact",
    "default_scene",
    "from_name",
    "make_optimizer",
    "normalised_k",
    "numerics",
    "resume",
    "run",
    "soft_scene",
]
