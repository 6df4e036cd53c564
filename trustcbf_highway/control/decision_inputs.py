"""The argument checks of :meth:`~trustcbf_highway.control.controller.TrustCBFController.decide`: shapes, bounds, ids, radii and finite readings, done once per call."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from trustcbf_highway.control.dynamics import Dynamics
from trustcbf_highway.control.qp import ProblemError
from trustcbf_highway.errors import ConfigError

if TYPE_CHECKING:
    from trustcbf_highway.control.decision_records import Neighbours

__all__ = ["checked_inputs", "checked_neighbours", "finite"]


def _bad_bounds(name: str, value: Any, k: int) -> ConfigError:
    return ConfigError(
        f"TrustCBFController.decide: {name} must be a finite array of shape ({k},), got {value!r}"
    )


def checked_inputs(
    dyn: Dynamics,
    x: Any,
    u_ref: Any,
    nb: Neighbours,
    dt: Any,
    lb: Any,
    ub: Any,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]:
    """The checks of :meth:`TrustCBFController.decide` (its Raises section), done once.

    Returns ``x``, ``u_ref`` clipped to the bounds, ``lb``, ``ub`` (float64, intersected with
    the model's bounds), the integer ``ids`` and the number of neighbours with a non-finite
    reading (0 on a clean frame). Cheap on the clean path: shape tests and one dot product per
    array.
    """
    where = "TrustCBFController.decide"
    k = dyn.input_dim
    x = np.asarray(x, dtype=float)
    u_ref = np.asarray(u_ref, dtype=float)
    if x.shape != (dyn.state_dim,):
        raise ConfigError(
            f"{where}: x must have shape ({dyn.state_dim},) for {type(dyn).__name__}, got {x.shape}"
        )
    if u_ref.shape != (k,):
        raise ConfigError(
            f"{where}: u_ref must have shape ({k},) for {type(dyn).__name__}, got {u_ref.shape}"
        )
    if not finite(x, u_ref):
        raise ConfigError(f"{where}: x and u_ref must be finite, got x={x}, u_ref={u_ref}")
    if type(dt) is not float and (isinstance(dt, bool) or not isinstance(dt, (int, float))):
        raise ConfigError(f"{where}: dt must be a positive number [s], got {dt!r}")
    if not 0.0 < dt < math.inf:
        raise ConfigError(f"{where}: dt must be a positive finite number [s], got {dt!r}")
    lo, hi = dyn.u_min, dyn.u_max
    if lb is not None:
        given = np.asarray(lb, dtype=float)
        if given.shape != (k,) or not finite(given):
            raise _bad_bounds("lb", lb, k)
        lo = np.maximum(given, lo)
    if ub is not None:
        given = np.asarray(ub, dtype=float)
        if given.shape != (k,) or not finite(given):
            raise _bad_bounds("ub", ub, k)
        hi = np.minimum(given, hi)
    if lb is not None or ub is not None:
        for i, (a, b) in enumerate(zip(lo.tolist(), hi.tolist())):
            if a > b:
                raise ConfigError(
                    f"{where}: input {i} has no admissible value: lb={lb!r} and ub={ub!r} "
                    f"intersected with the model's bounds [{dyn.u_min[i]:g}, {dyn.u_max[i]:g}] "
                    f"give [{a:g}, {b:g}]"
                )
    u_ref = np.minimum(np.maximum(u_ref, lo), hi)
    ids, bad = checked_neighbours(nb, where)
    return x, u_ref, lo, hi, ids, bad


def checked_neighbours(nb: Neighbours, where: str) -> tuple[np.ndarray, int]:
    """Shapes, ids and radii of ``nb``; returns the int ids and the count of bad readings."""
    raw = np.asarray(nb.ids)
    if raw.ndim != 1:
        raise ConfigError(f"{where}: Neighbours.ids must be 1-D, got shape {raw.shape}")
    m = raw.shape[0]
    if raw.dtype.kind in "iu":
        ids = raw.astype(int, copy=False)
    elif (
        raw.dtype.kind == "f"
        and m
        and bool((np.isfinite(raw) & (raw == np.round(raw)) & (np.abs(raw) < 2.0**63)).all())
    ):
        ids = raw.astype(int)
    elif m == 0:
        ids = np.zeros(0, dtype=int)
    else:
        raise ConfigError(f"{where}: Neighbours.ids must be finite integers, got {raw.tolist()!r}")
    if m and len(set(ids.tolist())) != m:
        seen, dup = set(), []
        for i in ids.tolist():
            (dup.append(i) if i in seen else seen.add(i))
        raise ConfigError(f"{where}: Neighbours.ids must be unique, got {dup} twice")
    y = np.asarray(nb.y, dtype=float)
    if y.ndim != 2 or y.shape[0] != m:
        raise ConfigError(f"{where}: Neighbours.y must have shape ({m}, n_j), got {y.shape}")
    n_j = y.shape[1]
    arrays = [y]
    for name, want in (
        ("y_hat", (m, n_j)), ("radius", (m,)), ("n_hat", (m, n_j)), ("accel", (m, 2)),
        ("accel_nominal", (m, 2)),
    ):  # fmt: skip
        value = getattr(nb, name)
        if value is None:
            if name in ("y_hat", "radius"):
                raise ConfigError(f"{where}: Neighbours.{name} is required")
            continue
        arr = np.asarray(value, dtype=float)
        if arr.shape != want:
            raise ConfigError(
                f"{where}: Neighbours.{name} must have shape {want} (m = {m} ids), got {arr.shape}"
            )
        arrays.append(arr)
    if nb.uncertain is not None and np.shape(nb.uncertain) != (n_j,):
        raise ConfigError(
            f"{where}: Neighbours.uncertain must have shape ({n_j},), got {np.shape(nb.uncertain)}"
        )
    radius = arrays[2]
    if m and (min(radius.tolist()) if m <= 32 else float(radius.min())) < 0.0:
        k = int(np.flatnonzero(radius < 0.0)[0])
        raise ProblemError(
            f"{where}: the uncertainty radius of neighbour {ids[k]} is {float(radius[k])!r}; radii "
            "must be >= 0 (a negative radius would switch its barrier off)"
        )
    if not m:
        return ids, 0
    flat = np.concatenate([a.ravel() for a in arrays])  # one dot product: finite or not
    if math.isfinite(flat.dot(flat)):
        return ids, 0
    bad = np.zeros(m, dtype=bool)
    for arr in arrays:
        bad |= ~np.isfinite(arr.reshape(m, -1)).all(axis=1)
    return ids, int(bad.sum())  # 0 when the dot product merely overflowed


def finite(*arrays: np.ndarray) -> bool:
    """True if every entry is finite (exact: plain floats for small vectors, else one dot product
    per array and the elementwise check only if that is not finite)."""
    if all(a.ndim == 1 and a.shape[0] <= 16 for a in arrays):
        return all(map(math.isfinite, [v for a in arrays for v in a.tolist()]))
    total = 0.0
    for a in arrays:
        flat = a.ravel()
        total += flat.dot(flat)
    return math.isfinite(total) or all(bool(np.isfinite(a).all()) for a in arrays)
