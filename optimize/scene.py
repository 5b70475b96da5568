"""Default scenes of the design loop (defined in ehl_jax.scenes): the soft elastomer hemisphere
in air (the CLI's defaults) and the paper's soft comparison at c/V0."""

from ehl_jax import scenes

DEFAULTS = scenes.DEFAULTS
default_scene = scenes.default_scene
soft_scene = scenes.soft_scene

__all__ = ["DEFAULTS", "default_scene", "soft_scene"]
