"""Two egos whose routes merge into one lane: the second follows the first (a virtual leader)."""

from __future__ import annotations

import math

import numpy as np

from trustcbf_highway.control.tactical_config import OTHER_FIRST

__all__ = ["merge_follow_gap"]


def merge_follow_gap(
    ego_out: np.ndarray,
    other_in: np.ndarray,
    other_out: np.ndarray,
    ego_to_merge: float,
    other_to_merge: float,
    decision: int,
) -> float:
    """The virtual gap [m] at which the ego follows another ego through their merge, or NaN.

    Two egos whose routes run into the same lane (the merge node: the start of the first lane
    both routes share) have only a *converging* conflict there, and one order for the pair
    (:func:`~trustcbf_highway.control.crossing_order.peer_order`). Taking the other second with
    a stopping row before the conflict's entry keeps the ego standing until the first ego has
    left the whole widened interval (about 25 m from a standstill, 4 s), although after the
    merge the two only drive one behind the other. The ego that goes second therefore follows
    the first one as a **virtual leader**: its distance to the merge node projected onto the
    ego's route, ``gap = ego_to_merge − other_to_merge`` (centre to centre), gets the rear-end
    row ``h = gap − L − τ v − d₀`` instead of the stopping row — the virtual-leader form of the
    OCBF merging barrier (Xiao & Cassandras, arXiv 1809.07916, Eq. (8); Xu, Xiao & Cassandras,
    arXiv 2010.02881). At the merge node the virtual gap is the real one; before it the two
    paths converge, so the real distance is not smaller.

    The rule applies only when (a) the pair's decision is other first, (b) every remaining
    conflict of the pair reaches the merge node on both routes (a pure merge: no crossing
    before it, where following would not keep the two apart), (c) the other ego is ahead,
    nearer the node than the ego, and (d) it has entered the conflict (its widened entry
    reached): before that the stopping row lets the ego drive up to its stop line, while the
    rear-end row to a virtual leader still far from the node would brake it down early (tuning
    seed 7: an ego stood 40 m before the junction). Otherwise NaN: the conflicts and their rows
    stay as they are.

    Parameters
    ----------
    ego_out : (k,) ndarray
        The ego's remaining distance to the (widened) exit of each conflict of the pair [m].
    other_in, other_out : (k,) ndarray
        The other ego's remaining distance to the (widened) entry and exit of each conflict,
        on its own route [m].
    ego_to_merge, other_to_merge : float
        Remaining distance of each ego to the merge node on its own route [m] (inf: the routes
        share no lane).
    decision : int
        The pair's order from the ego's side (EGO_FIRST / OTHER_FIRST).
    """
    if decision != OTHER_FIRST:
        return math.nan
    e_to, o_to = float(ego_to_merge), float(other_to_merge)
    if not (math.isfinite(e_to) and math.isfinite(o_to)):
        return math.nan
    ego_out = np.asarray(ego_out, float)
    other_in = np.asarray(other_in, float)
    other_out = np.asarray(other_out, float)
    if not ego_out.shape == other_in.shape == other_out.shape or ego_out.ndim != 1:
        raise ValueError(
            f"merge_follow_gap: ego_out {ego_out.shape}, other_in {other_in.shape} and "
            f"other_out {other_out.shape} must be 1-d with one entry per conflict each"
        )
    if not len(ego_out):
        return math.nan
    if not (np.all(ego_out >= e_to) and np.all(other_out >= o_to)):
        return math.nan  # some conflict ends before the merge node: a crossing
    if not np.any(other_in <= 0.0):
        return math.nan  # the other ego has not entered the merge yet: the stop row is freer
    gap = e_to - o_to
    return gap if gap > 0.0 else math.nan
