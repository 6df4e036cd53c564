"""Liveness for a group of egos: of two standing egos that wait only for each other, the one that
has stood longer goes first (a total order, so the egos of a group never wait in a cycle)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from trustcbf_highway.config import ConfigBase, param
from trustcbf_highway.control.tactical_config import EGO_FIRST, OTHER_FIRST

__all__ = ["PeerLivenessConfig", "stall_turn", "standing_since"]


@dataclass(frozen=True)
class PeerLivenessConfig(ConfigBase):
    """Parameters of :func:`stall_turn` and :func:`standing_since` (defaults: the liveness
    guard's standing speed, ``TacticalConfig.stall_speed_mps``)."""

    stand_speed_mps: float = param(0.5, gt=0.0, doc="slower than this an ego stands [m/s]")
    min_stand_s: float = param(
        1.0, ge=0.0, doc="the rule applies once one of the two has stood this long [s]"
    )


def standing_since(previous: float, now: float, speed: float, config: PeerLivenessConfig) -> float:
    """When the ego began to stand [s] (NaN while it moves): ``previous`` kept while it stands,
    ``now`` on the first step slower than ``stand_speed_mps``."""
    if not float(speed) < config.stand_speed_mps:  # also NaN: not standing
        return math.nan
    return float(previous) if math.isfinite(previous) else float(now)


def stall_turn(
    since_ego: float,
    since_other: float,
    now: float,
    id_ego: int,
    id_other: int,
    config: PeerLivenessConfig,
    held_ego: bool = False,
    held_other: bool = False,
) -> int:
    """The group rule's order for a pair of egos: EGO_FIRST / OTHER_FIRST, or 0 (it does not apply).

    The pairwise peer rule (:func:`~trustcbf_highway.control.crossing_order.peer_order`) decides
    each pair on *its* first conflict, from the two egos' distances to it; over a group of three
    or four egos those pairwise orders need not be consistent, and a cycle (A before B, B
    before C, C before A) is a deadlock of the whole group — the classic mutual wait of CBF-QP
    agents at a four-way junction (Grover, Liu, Sycara, arXiv 1911.09146; Chandra et al.,
    arXiv 2308.10966). This rule replaces the pairwise order by **one key per ego**, the same for
    all its pairs, whenever both egos stand (slower than ``stand_speed_mps``; ``since_*`` finite)
    and neither is held by traffic, and one of them has stood at least ``min_stand_s``: the ego
    that began standing earlier goes first (at the same time: the lower id). The key
    (standing-start time, id) is a total order, so no cycle can form; the ego with the
    smallest key goes first against every peer and can move. (No tie window: "within 0.2 s,
    then the id" is not transitive — three egos that began 0.15 s apart could form a cycle —
    and both egos read the same stored start times, so none is needed.) An ego held by traffic (``held_*``) is left to the pairwise rule
    (it goes second there): giving it the turn would make the others wait for an ego that
    cannot go.

    Both egos compute it from the same shared values (standing-start times, held bits, ids),
    with the roles swapped, so the answers are opposite (tested).
    """
    if held_ego or held_other:
        return 0
    s_e, s_o = float(since_ego), float(since_other)
    if not (math.isfinite(s_e) and math.isfinite(s_o)):
        return 0
    if float(now) - min(s_e, s_o) < config.min_stand_s:
        return 0
    return EGO_FIRST if (s_e, int(id_ego)) < (s_o, int(id_other)) else OTHER_FIRST
