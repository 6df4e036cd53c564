"""Tactical layer: a crossing order per path conflict and the CBF rows it implies (docs/tactical.md).

Pure numpy; the conflicts come in as plain arrays (built from highway-env's lane graph by
:mod:`trustcbf_highway.vehicles.paths`, or by hand — a merge point is a conflict like any other).

A **conflict** k is an interval of the ego's path ``[ego_in_k, ego_out_k]`` and an interval of
one path that car ``car_k`` can take ``[other_in_k, other_out_k]``, both as *remaining*
distances [m] (negative ``in`` = already inside). For every conflict the layer decides an
**order** (:data:`EGO_FIRST` or :data:`OTHER_FIRST`, :class:`CrossingOrder`) and then builds
rows of the ego's worst-case CBF-QP (:func:`stopping_rows`, :func:`rear_end_row`); the footprint
backstop is the package's pairwise barrier (``control/barriers.py``) on a short range.

This module is the layer's public face; each part lives in its own module:

* :mod:`~trustcbf_highway.control.tactical_config` — :class:`TacticalConfig`, the order codes
  (:data:`EGO_FIRST`, :data:`OTHER_FIRST`, :data:`NO_CONFLICT`) and :data:`REASONS`;
* :mod:`~trustcbf_highway.control.conflicts` — :class:`ConflictSet`, :func:`car_orders`;
* :mod:`~trustcbf_highway.control.crossing_order` — the order of one conflict
  (:class:`CrossingOrder`, :class:`OrderResult`, :func:`travel_time`) and the rule between two
  egos (:func:`peer_order`);
* :mod:`~trustcbf_highway.control.tactical_rows` — the rows it implies (:func:`stopping_rows`,
  :func:`rear_end_row`, :func:`footprint_axes`);
* :mod:`~trustcbf_highway.control.liveness` — :class:`LivenessGuard`.
"""

from __future__ import annotations

from trustcbf_highway.control.conflicts import ConflictSet, car_orders
from trustcbf_highway.control.crossing_order import (
    CrossingOrder,
    OrderResult,
    peer_order,
    travel_time,
)
from trustcbf_highway.control.liveness import LivenessGuard
from trustcbf_highway.control.tactical_config import (
    EGO_FIRST,
    NO_CONFLICT,
    OTHER_FIRST,
    REASONS,
    TacticalConfig,
)
from trustcbf_highway.control.tactical_rows import footprint_axes, rear_end_row, stopping_rows

__all__ = [
    "EGO_FIRST",
    "OTHER_FIRST",
    "NO_CONFLICT",
    "REASONS",
    "TacticalConfig",
    "ConflictSet",
    "OrderResult",
    "CrossingOrder",
    "LivenessGuard",
    "travel_time",
    "footprint_axes",
    "stopping_rows",
    "rear_end_row",
    "car_orders",
    "peer_order",
]
