"""Every design family by its saved name: ``design_from_dict`` reads a design's ``to_dict`` back
(the power law of design.py, the two-power family of family.py, the Bernstein free form of
bernstein.py; above all three, so that none imports another's module)."""

from __future__ import annotations

from .bernstein import BernsteinDesign
from .design import AbstractDesign, PowerLawDesign
from .family import TwoPowerDesign

__all__ = ["FAMILY_NAMES", "design_from_dict"]

FAMILY_NAMES = ("power_law", "two_power", "bernstein")


def design_from_dict(data: dict) -> AbstractDesign:
    """The design of a saved ``to_dict``.

    Raises:
        ValueError: an unknown ``family``."""
    family = data.get("family", "power_law")
    if family == "power_law":
        return PowerLawDesign.from_dict(data)
    if family == "two_power":
        return TwoPowerDesign.from_dict(data)
    if family == "bernstein":
        return BernsteinDesign.from_dict(data)
    raise ValueError(f"design family={family!r}: allowed are {', '.join(FAMILY_NAMES)}")
