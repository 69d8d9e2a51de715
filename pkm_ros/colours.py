"""The colour map of the type-II margin, shared by every view of the mechanism (RViz markers, the GIF)."""
from __future__ import annotations

__all__ = ["MARGIN_GREEN", "margin_colour"]

#: unit-free type-II margin (:func:`pkm_sim.kinematics.type2_margin`) at and above which the colour is green.
MARGIN_GREEN = 0.5


def margin_colour(margin: float) -> tuple[float, float, float]:
    """(r, g, b) in [0, 1]: red at a type-II singularity, through yellow, to green at a margin >= 0.5 (unit-free).

    >>> margin_colour(0.0), margin_colour(0.25), margin_colour(0.5), margin_colour(2.0)
    ((1.0, 0.0, 0.1), (1.0, 1.0, 0.1), (0.0, 1.0, 0.1), (0.0, 1.0, 0.1))
    """
    u = min(max(margin / MARGIN_GREEN, 0.0), 1.0)
    return (min(1.0, 2.0 * (1.0 - u)), min(1.0, 2.0 * u), 0.1)
