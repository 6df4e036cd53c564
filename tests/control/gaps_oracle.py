"""Test oracle: the merge's gap choice as it was before the speed-up of issue 14 (third stop),
kept verbatim only to check that the package chooses the same.

Not run by the package: ``GapSet.build`` and ``GapChooser.choose`` of ``control/gaps.py`` at
``458bb17``, as :func:`old_gap_set` and :class:`OracleGapChooser`.
"""

from __future__ import annotations

import numpy as np

from trustcbf_highway.control.gaps import GapChoice, GapChooser, GapSet, reach
from trustcbf_highway.control.tactical import EGO_FIRST, OTHER_FIRST
from trustcbf_highway.errors import ConfigError

__all__ = ["old_gap_set", "OracleGapChooser"]


class _OldGapSet(GapSet):
    @classmethod
    def build(cls, s, v, rho, ids=None) -> GapSet:
        """Validated construction (``ids`` default to 0..m-1)."""
        s = np.asarray(s, float).reshape(-1)
        m = len(s)
        v = np.asarray(v, float).reshape(-1)
        rho = np.asarray(rho, float).reshape(-1)
        ids = np.arange(m) if ids is None else np.asarray(ids, int).reshape(-1)
        for name, a in (("v", v), ("rho", rho), ("ids", ids)):
            if a.shape != (m,):
                raise ConfigError(f"GapSet.{name} needs {m} entries, got {a.shape[0]}")
        if not (np.all(np.isfinite(s)) and np.all(np.isfinite(v))):
            raise ConfigError("GapSet.s and GapSet.v must be finite")
        return cls(s, v, np.clip(np.where(np.isnan(rho), 0.0, rho), -1.0, 1.0), ids)



def old_gap_set(s, v, rho, ids=None) -> GapSet:
    """The old ``GapSet.build``."""
    return _OldGapSet.build.__func__(GapSet, s, v, rho, ids)


class OracleGapChooser(GapChooser):
    """:class:`GapChooser` with the old ``choose``."""

    def choose(
        self, ego_s: float, ego_v: float, cars: GapSet, zone: tuple[float, float]
    ) -> GapChoice:
        """Choose a gap.

        Parameters
        ----------
        ego_s : float
            Ego centre projected onto the target lane [m].
        ego_v : float
            Ego speed [m/s].
        cars : GapSet
            Target-lane cars.
        zone : (float, float)
            ``(zone_start, zone_end)``: where along the target lane the ego may enter it [m].
        """
        c = self.config
        z0, z1 = float(zone[0]), float(zone[1])
        if not (np.isfinite(z0) and np.isfinite(z1)) or z1 < z0:
            raise ConfigError(f"GapChooser.choose: zone needs start <= end, got {zone!r}")
        v = max(float(ego_v), 0.0)
        m = len(cars)
        order_idx = np.argsort(-cars.s, kind="stable")  # front to back
        s, vv, rho, ids = cars.s[order_idx], cars.v[order_idx], cars.rho[order_idx], cars.ids[
            order_idx]  # fmt: skip
        K = len(self._t)
        L = c.car_length_m
        # one reach() for every row: ego front (accelerating), ego back (braking), each car as a
        # lead (braking) and as a lag (its trust's acceleration); the cars' worst case lasts
        # worst_case_s, then they drive on at their present speed (self._tw, self._after)
        a_lag = self.lag_accel(rho)
        vmax = np.where(rho <= c.distrust_threshold, c.lag_speed_max_mps, vv + c.lag_speed_gain_mps)
        v0 = np.concatenate(([v, v], vv, vv))
        acc = np.concatenate(([c.ego_accel_mps2, -c.ego_brake_mps2],
                              np.full(m, -c.lead_brake_mps2), a_lag))  # fmt: skip
        lim = np.concatenate(([c.ego_speed_max_mps, c.ego_speed_min_mps], np.zeros(m), vmax))
        d = reach(v0[:, None], acc[:, None], lim[:, None], self._tt(m))
        hi_e, lo_e = ego_s + d[0], ego_s + d[1]
        # speed at t, for the headway terms (held within [v0, limit], v0 after the worst case)
        v0c, ac = v0[2:, None], acc[2:, None]
        lim_c = np.maximum(lim[2:, None], 0.0)
        v_w = np.where(self._before, np.clip(v0c + ac * self._tw, np.minimum(lim_c, v0c),
                                             np.maximum(lim_c, v0c)), v0c)  # fmt: skip
        # lead of gap g is car g-1 (g = 1..m), lag is car g (g = 0..m-1)
        upper = np.full((m + 1, K), np.inf)
        lower = np.full((m + 1, K), -np.inf)
        if m:
            sc = np.concatenate((s, s))[:, None]
            pos = sc + d[2:] + v0c * self._after
            upper[1:] = pos[:m] - (L + c.front_margin_m) - c.front_headway_s * v_w[:m]
            lower[:m] = pos[m:] + (L + c.rear_margin_m) + c.rear_headway_s * v_w[m:]
        lo = np.maximum(np.maximum(lower, lo_e), z0)
        hi = np.minimum(np.minimum(upper, hi_e), z1)
        width = hi - lo  # (m+1, K)
        ok = width >= c.min_width_m
        feasible = ok.any(axis=1)
        k_first = np.where(feasible, ok.argmax(axis=1), width.argmax(axis=1))
        g_idx = np.arange(m + 1)
        T = np.where(feasible, self._t[k_first], np.inf)
        size = (upper - lower)[g_idx, k_first]
        size = np.where(np.isfinite(size), size, c.size_cap_m)
        rho_lag = np.ones(m + 1)
        rho_lag[:m] = rho
        gap_ids = [
            (int(ids[g - 1]) if g > 0 else -1, int(ids[g]) if g < m else -1) for g in range(m + 1)
        ]
        cost = (c.time_weight * T - c.size_weight * np.minimum(size, c.size_cap_m)
                - c.trust_weight * rho_lag)  # fmt: skip
        if self._last is not None:
            for g, key in enumerate(gap_ids):
                if key == self._last:
                    cost[g] -= c.hysteresis
        if feasible.any():
            g = int(np.argmin(np.where(feasible, cost, np.inf)))
        else:  # the least infeasible: the widest best interval
            best_w = width.max(axis=1)
            g = int(np.argmax(best_w))
        switched = self._last is not None and gap_ids[g] != self._last
        self._last = gap_ids[g]
        lead = int(order_idx[g - 1]) if g > 0 else -1
        lag = int(order_idx[g]) if g < m else -1
        order = np.full(m, EGO_FIRST, dtype=int)
        if g > 0:
            order[order_idx[:g]] = OTHER_FIRST
        lower0, upper0 = float(lower[g, 0]), float(upper[g, 0])
        return GapChoice(
            lead=lead, lag=lag, lead_id=gap_ids[g][0], lag_id=gap_ids[g][1],
            feasible=bool(feasible[g]), merge_time_s=float(T[g]), size_m=float(size[g]),
            lower_m=lower0, upper_m=upper0, open_now=bool(lower0 <= ego_s <= upper0),
            order=order, switched=bool(switched), cost=np.where(feasible, cost, np.inf),
        )  # fmt: skip
