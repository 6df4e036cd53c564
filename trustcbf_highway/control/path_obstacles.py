"""Bodies on the ego's path: how far the ego can drive along its path before its footprint first
touches a car's (:func:`first_contact`); the tactical layer's obstacle rows (docs/tactical.md §3).

The crossing order reasons about *conflict zones* between paths; a car standing at a zone's
edge whose body already reaches into the ego's swept path is not a question of order but an
obstacle. This module answers, with plain arrays, where along the sampled path the ego's
rectangle (inflated by a margin) first overlaps each car's rectangle — the separating axis test
of two oriented rectangles, vectorised over cars × path samples.
"""

from __future__ import annotations

import numpy as np

__all__ = ["first_contact"]


def first_contact(
    path_xy: np.ndarray,
    path_heading: np.ndarray,
    path_s: np.ndarray,
    ego_half: tuple[float, float],
    car_xy: np.ndarray,
    car_heading: np.ndarray,
    car_half: tuple[float, float],
    margin: float = 0.0,
) -> np.ndarray:
    """Path position at which the ego's footprint first overlaps each car's, ``inf`` if never.

    The ego's footprint is the rectangle of half-length / half-width ``ego_half`` (each grown by
    ``margin``) centred on a path sample and aligned with the path's heading there; each car's
    is its own rectangle (``car_half``) at its position and heading. Two rectangles overlap when
    no axis among their four edge normals separates their projections (separating axis theorem;
    touching counts as overlap).

    Parameters
    ----------
    path_xy : (N, 2) ndarray
        Samples of the ego's path, in order [m].
    path_heading : (N,) ndarray
        The path's heading at each sample [rad].
    path_s : (N,) ndarray
        Path coordinate of each sample [m] (any origin; returned as is).
    ego_half : (float, float)
        The ego's half length and half width [m].
    car_xy : (m, 2) ndarray
    car_heading : (m,) ndarray
    car_half : (float, float)
        The cars' half length and half width [m].
    margin : float
        Clearance added to the ego's half extents [m].

    Returns
    -------
    (m,) ndarray
        ``path_s`` of the first overlapping sample per car; ``inf`` where none overlaps, and
        for a car whose position or heading is not finite (no test is possible).
    """
    path_xy = np.asarray(path_xy, float).reshape(-1, 2)
    car_xy = np.asarray(car_xy, float).reshape(-1, 2)
    m, n = len(car_xy), len(path_xy)
    out = np.full(m, np.inf)
    if m == 0 or n == 0:
        return out
    a_l, a_w = float(ego_half[0]) + margin, float(ego_half[1]) + margin
    b_l, b_w = float(car_half[0]), float(car_half[1])
    pa = np.asarray(path_heading, float).reshape(1, n)
    pb = np.asarray(car_heading, float).reshape(m, 1)
    good = np.isfinite(car_xy).all(axis=1) & np.isfinite(pb[:, 0])
    if not good.all():  # a bad reading: no test possible, no contact (no NaN warnings)
        car_xy = np.where(good[:, None], car_xy, 0.0)
        pb = np.where(good[:, None], pb, 0.0)
    ca, sa, cb, sb = np.cos(pa), np.sin(pa), np.cos(pb), np.sin(pb)
    dx = car_xy[:, :1] - path_xy[None, :, 0]  # (m, N): car centre − ego centre
    dy = car_xy[:, 1:] - path_xy[None, :, 1]
    # cosines between the ego's axes (ca, sa) / (−sa, ca) and the car's (cb, sb) / (−sb, cb)
    c_ll = np.abs(ca * cb + sa * sb)  # ego long · car long  (= |cos Δψ|)
    c_lw = np.abs(-ca * sb + sa * cb)  # ego long · car lat   (= |sin Δψ|)
    # c_wl = c_lw and c_ww = c_ll for two rectangles
    sep = np.abs(dx * ca + dy * sa) > a_l + b_l * c_ll + b_w * c_lw  # ego's long axis
    sep |= np.abs(-dx * sa + dy * ca) > a_w + b_l * c_lw + b_w * c_ll  # ego's lateral axis
    sep |= np.abs(dx * cb + dy * sb) > b_l + a_l * c_ll + a_w * c_lw  # car's long axis
    sep |= np.abs(-dx * sb + dy * cb) > b_w + a_l * c_lw + a_w * c_ll  # car's lateral axis
    hit = ~sep
    hit &= good[:, None]
    any_hit = hit.any(axis=1)
    if np.any(any_hit):
        first = np.argmax(hit, axis=1)
        out[any_hit] = np.asarray(path_s, float)[first[any_hit]]
    return out
