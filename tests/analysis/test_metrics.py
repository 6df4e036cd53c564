"""Episode metrics on hand-built trajectories with known answers (docs/contracts.md records)."""

import math

import numpy as np
import pandas as pd
import pytest
from hypothesis import given
from hypothesis import strategies as st

from trustcbf_highway.analysis.metrics import (
    EGO_STEP_DTYPES,
    EPISODE_METRICS,
    METRIC_DOCS,
    METRIC_DTYPES,
    PAIR_STEP_DTYPES,
    cast_frame,
    classify_interactions,
    confusion_matrix,
    episode_metrics,
    scene_trust_counts,
    step_records,
)
from trustcbf_highway.errors import BenchmarkError, ConfigError

INF = math.inf


def neighbour(
    vid, label, *, rho=0.0, h=1.0, ttc=INF, gap=20.0, acting=False, h0=None, relevant=True
):
    return {
        "id": vid,
        "label": label,
        "h": h,
        **({} if h0 is None else {"h0": h0}),
        "relevant": relevant,
        "alpha": 1.0,
        "rho": rho,
        "rho_d": 0.0,
        "rho_theta": 0.5,
        "d": 0.0,
        "gap_m": gap,
        "ttc_s": ttc,
        "acting": acting,
    }


def ego(
    vid=0,
    *,
    speed=10.0,
    a=0.0,
    a_ref=0.0,
    omega=0.0,
    omega_ref=0.0,
    qp="optimal",
    fallback=False,
    solve_us=100.0,
    goal=False,
    crashed=False,
    collision_with=None,
    collision_label=None,
    at_fault=None,
    neighbours=(),
    controller="trust",
):
    return {
        "ego": vid,
        "controller": controller,
        "x_m": 0.0,
        "y_m": 0.0,
        "heading_rad": 0.0,
        "speed_mps": speed,
        "u": [a, omega],
        "u_ref": [a_ref, omega_ref],
        "qp_status": qp,
        "solve_time_us": solve_us,
        "fallback": fallback,
        "slack": 0.0,
        "goal_reached": goal,
        "crashed": crashed,
        "collision_with": collision_with,
        "collision_label": collision_label,
        "ego_at_fault": at_fault,
        "neighbours": list(neighbours),
    }


def step(t, *egos):
    return {"time_s": t, "egos": list(egos), "collisions": []}


def metrics_of(infos, dt_s=0.1):
    ego_steps, pair_steps = step_records(infos, "ep")
    return episode_metrics(ego_steps, pair_steps, dt_s).iloc[0]


def pairs_frame(rows):
    """Pair steps from (ego, neighbour, label, t_s, rho[, acting]) tuples."""
    out = []
    for r in rows:
        e, n, label, t, rho = r[:5]
        acting = r[5] if len(r) > 5 else False
        out.append(
            {
                "episode": "ep",
                "ego": e,
                "t_s": t,
                "neighbour": n,
                "label": label,
                "h": 1.0,
                "alpha": 1.0,
                "rho": rho,
                "rho_d": 0.0,
                "rho_theta": 0.5,
                "d": 0.0,
                "gap_m": 10.0,
                "ttc_s": INF,
                "acting": acting,
                "attacking": acting,
            }
        )
    return pd.DataFrame(out, columns=list(PAIR_STEP_DTYPES))


def ego_frame_for(pair_steps):
    times = sorted(pair_steps["t_s"].unique())
    infos = [step(t, ego(0)) for t in times]
    return step_records(infos, "ep")[0]


# -- step records ------------------------------------------------------------------------------
def test_step_records_flattens_egos_and_neighbours():
    infos = [
        step(0.1, ego(0, a=1.0, a_ref=2.0, neighbours=[neighbour(3, "cooperative")]), ego(1)),
        {"trustcbf": step(0.2, ego(0), ego(1, neighbours=[neighbour(3, "cooperative")]))},
    ]
    ego_steps, pair_steps = step_records(infos, "ep7")
    assert list(ego_steps.columns) == list(EGO_STEP_DTYPES)
    assert list(pair_steps.columns) == list(PAIR_STEP_DTYPES)
    assert len(ego_steps) == 4 and len(pair_steps) == 2
    first = ego_steps.iloc[0]
    assert (first["episode"], first["ego"], first["t_s"]) == ("ep7", 0, 0.1)
    assert (first["a_mps2"], first["a_ref_mps2"]) == (1.0, 2.0)
    assert ego_steps["ego_at_fault"].dtype == "boolean"
    assert pair_steps["ego"].tolist() == [0, 1]


def test_step_records_names_a_missing_field():
    with pytest.raises(BenchmarkError, match="step 1: .* no 'time_s'"):
        step_records([step(0.1, ego(0)), {"egos": []}], "ep")


def test_registry_docs_and_dtypes_name_the_same_metrics():
    assert list(EPISODE_METRICS) == list(METRIC_DOCS) == list(METRIC_DTYPES)
    ego_steps, pair_steps = step_records([step(0.1, ego(0))], "ep")
    frame = episode_metrics(ego_steps, pair_steps, 0.1)
    assert list(frame.columns) == ["episode", "ego", *EPISODE_METRICS]


# -- outcome metrics ---------------------------------------------------------------------------
def test_known_collision_reports_label_and_fault():
    infos = [step(0.1 * k, ego(0)) for k in range(1, 4)]
    crash = ego(0, crashed=True, collision_with=4, collision_label="aggressive", at_fault=False)
    infos += [step(0.4, crash), step(0.5, ego(0, crashed=True, goal=True))]
    m = metrics_of(infos)
    assert m["collided"]
    assert m["collision_label"] == "aggressive"
    assert m["ego_at_fault"] == False  # noqa: E712
    assert not m["success"]  # the goal came after the crash


def test_no_collision_gives_na_label_and_fault():
    m = metrics_of([step(0.1, ego(0)), step(0.2, ego(0))])
    assert not m["collided"]
    assert m["collision_label"] is None or pd.isna(m["collision_label"])
    assert pd.isna(m["ego_at_fault"])


def test_success_and_time_to_goal():
    infos = [step(0.2 * k, ego(0, goal=k >= 12)) for k in range(1, 16)]
    m = metrics_of(infos, dt_s=0.2)
    assert m["success"]
    assert m["time_to_goal_s"] == pytest.approx(2.4)
    never = metrics_of([step(0.2 * k, ego(0)) for k in range(1, 5)], dt_s=0.2)
    assert not never["success"] and math.isnan(never["time_to_goal_s"])


def test_known_min_ttc_gap_and_h():
    ttcs = [INF, 5.0, 2.5, INF]
    infos = [
        step(
            0.1 * (k + 1),
            ego(
                0,
                neighbours=[
                    neighbour(1, "aggressive", ttc=ttc, gap=10.0 - k, h=0.5 - 0.2 * k),
                    neighbour(2, "indifferent", ttc=INF, gap=30.0),
                ],
            ),
        )
        for k, ttc in enumerate(ttcs)
    ]
    m = metrics_of(infos)
    assert m["min_ttc_s"] == 2.5
    assert m["min_gap_m"] == 7.0
    assert m["min_h"] == pytest.approx(0.5 - 0.6)


def test_never_closing_gives_infinite_min_ttc():
    infos = [step(0.1, ego(0, neighbours=[neighbour(1, "cooperative", ttc=INF)]))]
    assert metrics_of(infos)["min_ttc_s"] == INF


def test_jerk_of_a_equal_t_squared():
    # a = t² sampled at t = 0.1 … 1.0: |Δa/Δt| = t_k + t_{k+1} = 0.1 (2k + 1), k = 1 … 9 -> mean 1.1
    infos = [step(0.1 * k, ego(0, a=(0.1 * k) ** 2)) for k in range(1, 11)]
    assert metrics_of(infos)["mean_abs_jerk_mps3"] == pytest.approx(1.1)


def test_jerk_needs_two_steps():
    assert math.isnan(metrics_of([step(0.1, ego(0, a=1.0))])["mean_abs_jerk_mps3"])


def test_intervention_is_the_euclidean_norm_of_the_input_change():
    infos = [step(0.1, ego(0, a=1.0, a_ref=4.0, omega=0.0, omega_ref=4.0)), step(0.2, ego(0))]
    assert metrics_of(infos)["intervention_mean"] == pytest.approx((5.0 + 0.0) / 2)


def test_qp_status_counts_and_solve_time_percentiles():
    statuses = ["optimal", "relaxed", "fallback", "none", "relaxed"]
    infos = [
        step(0.1 * (k + 1), ego(0, qp=s, fallback=s == "fallback", solve_us=float(k + 1)))
        for k, s in enumerate(statuses)
    ]
    m = metrics_of(infos)
    assert m["qp_infeasible_steps"] == 3
    assert m["fallback_steps"] == 1
    assert m["solve_time_us_p50"] == 3.0
    assert m["solve_time_us_p99"] == pytest.approx(np.percentile([1, 2, 3, 4, 5], 99))


@pytest.mark.parametrize(
    ("slow_steps", "goal_from", "expected"),
    [(15, None, True), (14, None, False), (20, 5, False)],
)
def test_stuck_needs_three_seconds_below_half_a_metre_per_second(slow_steps, goal_from, expected):
    dt = 0.2
    speeds = [10.0] * 3 + [0.2] * slow_steps + [10.0] * 3
    infos = [
        step(dt * (k + 1), ego(0, speed=v, goal=goal_from is not None and k >= goal_from))
        for k, v in enumerate(speeds)
    ]
    assert bool(metrics_of(infos, dt_s=dt)["stuck"]) is expected


def test_no_neighbours_gives_nan_pair_and_trust_metrics():
    m = metrics_of([step(0.1, ego(0)), step(0.2, ego(0))])
    for name in (
        "min_h",
        "min_ttc_s",
        "min_gap_m",
        "trust_accuracy",
        "trust_accuracy_acted",
        "trust_false_alarm_indifferent",
        "time_to_classify_s",
    ):
        assert math.isnan(m[name]), name
    assert m["mean_speed_mps"] == 10.0


def test_controllers_without_trust_still_get_safety_metrics():
    nb = neighbour(1, "aggressive", rho=math.nan, h=0.3, ttc=4.0)
    m = metrics_of([step(0.1, ego(0, controller="idm", neighbours=[nb]))])
    assert m["min_h"] == 0.3 and m["min_ttc_s"] == 4.0
    assert math.isnan(m["trust_accuracy"])


def test_metrics_per_episode_and_ego_keep_their_order():
    e1 = step_records([step(0.1, ego(0)), step(0.1 * 2, ego(0))], "b")
    e2 = step_records([step(0.1, ego(0, speed=2.0), ego(1, speed=4.0))], "a")
    frame = episode_metrics(
        pd.concat([e1[0], e2[0]], ignore_index=True), pd.concat([e1[1], e2[1]]), 0.1
    )
    assert list(zip(frame["episode"], frame["ego"])) == [("b", 0), ("a", 0), ("a", 1)]
    assert frame["mean_speed_mps"].tolist() == [10.0, 2.0, 4.0]


def test_unknown_metric_name_suggests_the_closest():
    ego_steps, pair_steps = step_records([step(0.1, ego(0))], "ep")
    with pytest.raises(ConfigError, match="did you mean 'min_ttc_s'"):
        episode_metrics(ego_steps, pair_steps, 0.1, metrics=["min_tcc_s"])


# -- trust -------------------------------------------------------------------------------------
TRUST_ROWS = [
    # cooperative, running mean -0.2, -0.05, 0.133, 0.225: right sign from t = 3 -> 2 s
    *[(0, 1, "cooperative", t, r) for t, r in zip((1, 2, 3, 4), (-0.2, 0.1, 0.5, 0.5))],
    # cooperative with mean rho < 0: wrong
    *[(0, 2, "cooperative", t, -0.3) for t in (1, 2)],
    # aggressive, right from its first step (t = 2) -> 0 s
    *[(0, 3, "aggressive", t, -0.1) for t in (2, 3)],
    # indifferent: one false alarm (mean < 0), one not
    *[(0, 4, "indifferent", t, -0.05) for t in (1, 2)],
    *[(0, 5, "indifferent", t, 0.05) for t in (1, 2)],
]


def test_trust_accuracy_false_alarm_and_time_to_classify_on_a_hand_built_frame():
    pair_steps = pairs_frame(TRUST_ROWS)
    m = episode_metrics(ego_frame_for(pair_steps), pair_steps, 1.0).iloc[0]
    assert m["trust_accuracy"] == pytest.approx(2 / 3)
    assert m["trust_false_alarm_indifferent"] == pytest.approx(1 / 2)
    assert m["time_to_classify_s"] == pytest.approx((2.0 + 0.0) / 2)  # the wrong one is left out
    assert math.isnan(m["trust_accuracy_acted"])  # nobody acted


def test_time_to_classify_waits_until_the_sign_stays():
    # running mean 0.3, -0.3, 0.1, 0.1: right at t = 0 but only for good from t = 2
    pair_steps = pairs_frame(
        [(0, 1, "cooperative", t, r) for t, r in zip((0, 1, 2, 3), (0.3, -0.9, 0.9, 0.1))]
    )
    m = episode_metrics(ego_frame_for(pair_steps), pair_steps, 1.0).iloc[0]
    assert m["time_to_classify_s"] == 2.0


def test_nan_rho_steps_are_ignored_in_the_interaction_mean():
    pair_steps = pairs_frame(
        [(0, 1, "aggressive", 1, math.nan), (0, 1, "aggressive", 2, -0.4)]
        + [(0, 2, "cooperative", 1, math.nan)]
    )
    m = episode_metrics(ego_frame_for(pair_steps), pair_steps, 1.0).iloc[0]
    assert m["trust_accuracy"] == 1.0  # the all-NaN cooperative interaction takes no part
    assert m["time_to_classify_s"] == 1.0


def test_classify_interactions_thresholds_onset_and_window():
    rows = [
        # aggressive, acts at t = 3; rho -0.5 on 3..5 then recovers: window mean -0.5 -> correct
        *[(0, 1, "aggressive", t, 0.0, False) for t in (1, 2)],
        *[(0, 1, "aggressive", t, -0.5, True) for t in (3, 4, 5)],
        *[(0, 1, "aggressive", t, 0.9, False) for t in (6, 7, 8, 9)],
        # cooperative, acts at t = 1 but trust answers only after 2 s: window mean 0.0 -> wrong
        *[(0, 2, "cooperative", t, 0.0, True) for t in (1, 2, 3)],
        *[(0, 2, "cooperative", t, 0.8, True) for t in (4, 5)],
        # indifferent, never acts
        *[(0, 3, "indifferent", t, 0.02) for t in (1, 2)],
    ]
    table = classify_interactions(pairs_frame(rows)).set_index("neighbour")
    assert table.loc[1, "predicted"] == "cooperative"  # mean over all 9 steps is +0.233
    assert table.loc[1, "onset_s"] == 3.0 and table.loc[1, "acted"]
    assert table.loc[1, "rho_within_2s"] == pytest.approx(-0.5)
    assert table.loc[1, "correct_within_2s"] == True  # noqa: E712
    assert table.loc[2, "predicted"] == "cooperative"
    assert table.loc[2, "correct_within_2s"] == False  # noqa: E712
    assert table.loc[3, "predicted"] == "indifferent" and not table.loc[3, "acted"]
    assert pd.isna(table.loc[3, "correct_within_2s"]) and math.isnan(table.loc[3, "onset_s"])
    strict = classify_interactions(pairs_frame(rows), coop_threshold=0.01).set_index("neighbour")
    assert strict.loc[3, "predicted"] == "cooperative"


def test_decisive_phase_onset_is_scored_separately():
    frame = pairs_frame(
        [
            # aggressive: sets up at t = 1 (looks cooperative), attacks at t = 4
            *[(0, 1, "aggressive", t, 0.5, True) for t in (1, 2, 3)],
            *[(0, 1, "aggressive", t, r, True) for t, r in ((4, 0.2), (5, -0.3), (6, -0.6))],
            *[(0, 1, "aggressive", t, -0.6, False) for t in (7, 8, 9)],
        ]
    )
    frame["attacking"] = frame["t_s"].between(4, 6)
    table = classify_interactions(frame).set_index("neighbour")
    assert table.loc[1, "onset_s"] == 1.0 and table.loc[1, "correct_within_2s"] == False  # noqa: E712
    assert table.loc[1, "attacked"] and table.loc[1, "attack_onset_s"] == 4.0
    assert table.loc[1, "rho_within_2s_of_attack"] == pytest.approx(-0.6)
    assert table.loc[1, "correct_within_2s_of_attack"] == True  # noqa: E712
    # without an ``attacking`` column (older records) the decisive onset is the acting onset
    old = classify_interactions(frame.drop(columns="attacking")).set_index("neighbour")
    assert old.loc[1, "attack_onset_s"] == 1.0
    assert old.loc[1, "correct_within_2s_of_attack"] == False  # noqa: E712


def test_records_without_attacking_take_acting_when_mixed_with_new_ones():
    """A resumed run concatenates pair records written before ``attacking`` existed (NaN after
    the concat) with new ones: the old rows must take ``acting``, never cast NaN to True."""
    old = pairs_frame([(0, 1, "indifferent", t, 0.0, False) for t in (1, 2)]).drop(
        columns="attacking"
    )
    new = pairs_frame([(0, 2, "aggressive", t, -0.5, True) for t in (1, 2)])
    new["attacking"] = [False, True]
    mixed = cast_frame(pd.concat([old, new], ignore_index=True), PAIR_STEP_DTYPES)
    assert mixed["attacking"].dtype == bool
    assert mixed["attacking"].tolist() == [False, False, False, True]
    table = classify_interactions(mixed).set_index("neighbour")
    assert not table.loc[1, "attacked"] and math.isnan(table.loc[1, "attack_onset_s"])
    assert table.loc[2, "attack_onset_s"] == 2.0
    alone = cast_frame(old, PAIR_STEP_DTYPES)  # an old file read back on its own
    assert alone["attacking"].tolist() == [False, False]


def test_confusion_matrix_counts_labels_by_prediction():
    table = classify_interactions(pairs_frame(TRUST_ROWS))
    cm = confusion_matrix(table)
    assert cm.shape == (3, 3)
    assert list(cm.index) == list(cm.columns) == ["cooperative", "aggressive", "indifferent"]
    assert cm.loc["cooperative", "cooperative"] == 1  # mean 0.225
    assert cm.loc["cooperative", "aggressive"] == 1  # mean -0.3
    assert cm.loc["aggressive", "indifferent"] == 1  # mean -0.1 is inside the dead band
    assert cm.loc["indifferent", "indifferent"] == 2
    assert cm.to_numpy().sum() == 5
    assert confusion_matrix(table, normalize=True).loc["cooperative"].sum() == pytest.approx(1.0)


def test_thresholds_must_be_ordered():
    with pytest.raises(ConfigError, match="must not exceed"):
        classify_interactions(pairs_frame(TRUST_ROWS), coop_threshold=-0.2, aggr_threshold=0.2)


@given(st.lists(st.floats(-1, 1, allow_nan=False), min_size=1, max_size=30))
def test_time_to_classify_is_nan_exactly_when_the_final_sign_is_wrong(rhos):
    pair_steps = pairs_frame([(0, 1, "aggressive", float(t), r) for t, r in enumerate(rhos)])
    m = episode_metrics(ego_frame_for(pair_steps), pair_steps, 1.0).iloc[0]
    assert (m["trust_accuracy"] == 1.0) == (np.mean(rhos) < 0)
    if m["trust_accuracy"] == 1.0:
        assert 0.0 <= m["time_to_classify_s"] <= len(rhos) - 1
    else:
        assert math.isnan(m["time_to_classify_s"])


# -- scene-level counts ------------------------------------------------------------------------
def test_scene_trust_counts_by_time():
    rows = [
        *[(0, 1, "aggressive", t, r) for t, r in ((1, 0.0), (2, -0.3), (3, -0.5))],  # from 2
        *[(0, 2, "cooperative", t, r) for t, r in ((2, 0.2), (3, 0.4))],  # trusted at 2
        *[(0, 3, "indifferent", t, 0.05) for t in (3, 4)],  # rated at 3, inside the dead band
        *[(0, 4, "aggressive", t, r) for t, r in ((1, 0.5), (4, -0.2))],  # trusted, then not
        (0, 5, "cooperative", 1, math.nan),  # never rated
        *[(1, 1, "aggressive", t, -0.9) for t in (5, 6)],  # a second ego
    ]
    counts = scene_trust_counts(pairs_frame(rows), [0.0, 1.0, 2.0, 4.0])
    ego0 = counts[counts["ego"] == 0].set_index("t_s")
    assert ego0["n_rated"].tolist() == [0, 2, 3, 4]
    assert ego0["n_trusted"].tolist() == [0, 1, 2, 2]
    assert ego0["n_distrusted"].tolist() == [0, 0, 1, 2]
    ego1 = counts[counts["ego"] == 1]
    assert ego1["n_distrusted"].tolist() == [0, 0, 0, 0]  # its first step is at t = 5
    assert counts["n_rated"].dtype == "int64"
    stricter = scene_trust_counts(pairs_frame(rows), [4.0], aggr_threshold=-0.4)
    assert stricter.set_index("ego").loc[0, "n_distrusted"] == 1


def test_scene_trust_counts_rejects_bad_times_and_handles_no_pairs():
    frame = pairs_frame(TRUST_ROWS)
    with pytest.raises(ConfigError, match="times_s must be a non-empty list"):
        scene_trust_counts(frame, [1.0, -2.0])
    with pytest.raises(ConfigError, match="times_s"):
        scene_trust_counts(frame, [])
    with pytest.raises(ConfigError, match="must not exceed"):
        scene_trust_counts(frame, [1.0], coop_threshold=-0.5, aggr_threshold=0.5)
    empty = scene_trust_counts(frame.iloc[:0], [1.0])
    assert empty.empty and "n_distrusted" in empty.columns
    assert empty["t_s"].dtype == "float64" and empty["n_rated"].dtype == "int64"


def test_scene_trust_counts_keeps_episodes_with_the_same_ego_apart():
    a = pairs_frame([(0, 1, "aggressive", 1.0, -0.5), (0, 2, "aggressive", 1.0, -0.5)])
    b = pairs_frame([(0, 1, "cooperative", 1.0, 0.5)]).assign(episode="ep2")
    counts = scene_trust_counts(pd.concat([a, b], ignore_index=True), [2.0]).set_index("episode")
    assert counts.loc["ep", "n_distrusted"] == 2 and counts.loc["ep", "n_trusted"] == 0
    assert counts.loc["ep2", "n_distrusted"] == 0 and counts.loc["ep2", "n_trusted"] == 1
    assert counts.loc["ep2", "n_rated"] == 1


@given(
    st.lists(
        st.tuples(st.integers(1, 4), st.integers(0, 9), st.floats(-1, 1, allow_nan=False)),
        min_size=1,
        max_size=40,
    )
)
def test_scene_trust_counts_grow_with_time_and_stay_within_the_rated(rows):
    frame = pairs_frame([(0, n, "indifferent", float(t), r) for n, t, r in rows])
    counts = scene_trust_counts(frame, [0.0, 2.0, 5.0, 9.0])
    for col in ("n_rated", "n_trusted", "n_distrusted"):
        assert counts[col].is_monotonic_increasing
    assert (counts["n_trusted"] <= counts["n_rated"]).all()
    assert (counts["n_distrusted"] <= counts["n_rated"]).all()
    assert counts["n_rated"].iloc[-1] == len({n for n, _, _ in rows})


def test_stalls_and_path_fallbacks_are_the_last_counter_or_na():
    from trustcbf_highway.analysis.metrics import episode_metrics, step_records

    def info(t, stalls):
        ego = {"ego": 0, "speed_mps": 0.0, "goal_reached": False, "crashed": False}
        if stalls is not None:
            ego.update(stalls=stalls, path_fallbacks=2 * stalls)
        return {"time_s": t, "egos": [ego]}

    ego_steps, pairs = step_records([info(1.0, 0), info(2.0, 1), info(3.0, 1)], "e")
    m = episode_metrics(ego_steps, pairs, 1.0).iloc[0]
    assert m["stalls"] == 1 and m["path_fallbacks"] == 2
    ego_steps, pairs = step_records([info(1.0, None), info(2.0, None)], "e")
    m = episode_metrics(ego_steps, pairs, 1.0).iloc[0]
    assert m["stalls"] is pd.NA and m["path_fallbacks"] is pd.NA


def _harm_frames(rho, a, gap, attacking, label="aggressive"):
    t = [0.5 * (k + 1) for k in range(len(rho))]
    pairs = pd.DataFrame({
        "episode": "e", "ego": 0, "t_s": t, "neighbour": 1, "label": label, "rho": rho,
        "gap_m": gap, "acting": attacking, "attacking": attacking,
    })  # fmt: skip
    steps = pd.DataFrame({"episode": "e", "ego": 0, "t_s": t, "a_mps2": a})
    return pairs, steps


def test_flagged_before_harm_by_hand():
    from trustcbf_highway.analysis.metrics import harm_table

    # attack from step 2 (t = 1.5); the ego brakes at -3 m/s^2 at t = 2.5; closest approach later
    rho = [0.0, -0.05, -0.2, -0.4, -0.5, -0.5]
    a = [0.0, 0.0, -1.0, -3.0, -1.0, 0.0]
    gap = [20.0, 15.0, 10.0, 8.0, 5.0, 9.0]
    attacking = [False, False, True, True, True, True]
    row = harm_table(*_harm_frames(rho, a, gap, attacking)).iloc[0]
    assert row["harm_t_s"] == 2.0 and row["harm_cause"] == "brake"
    assert row["rho_before_harm"] == -0.2 and bool(row["flagged_before_harm"])
    # flagged one step too late: the last rho before the braking is -0.05
    late = harm_table(*_harm_frames([0, -0.05, -0.05, -0.4, -0.5, -0.5], a, gap, attacking))
    assert not bool(late.iloc[0]["flagged_before_harm"])
    # no hard braking: harm is the closest approach (t = 2.5); rho before it -0.4
    soft = harm_table(*_harm_frames(rho, [0.0] * 6, gap, attacking)).iloc[0]
    assert soft["harm_cause"] == "closest_approach" and soft["harm_t_s"] == 2.5
    assert soft["rho_before_harm"] == -0.4
    # a car that never attacked, or a non-aggressive one, is not scored
    never = harm_table(*_harm_frames(rho, a, gap, [False] * 6)).iloc[0]
    assert pd.isna(never["flagged_before_harm"])
    coop = harm_table(*_harm_frames(rho, a, gap, attacking, label="cooperative")).iloc[0]
    assert pd.isna(coop["flagged_before_harm"])


def test_harm_table_rejects_a_bad_brake_threshold():
    from trustcbf_highway.analysis.metrics import harm_table

    with pytest.raises(ConfigError, match="brake_mps2 must be a positive number"):
        harm_table(*_harm_frames([0.0], [0.0], [1.0], [True]), brake_mps2=0)


def test_min_h0_is_the_smallest_position_barrier_of_relevant_pairs():
    infos = [
        step(0.1, ego(0, neighbours=[neighbour(1, "aggressive", h=-2.0, h0=0.4),
                                     neighbour(2, "cooperative", h0=-3.0, relevant=False)])),
        step(0.2, ego(0, neighbours=[neighbour(1, "aggressive", h=0.5, h0=0.1)])),
    ]  # fmt: skip
    m = metrics_of(infos)
    assert m["min_h0"] == pytest.approx(0.1)  # the ignored car behind does not count
    assert m["min_h"] == pytest.approx(-2.0)  # the high-order value can be < 0 while h0 > 0


def test_min_h0_is_nan_for_records_without_the_column():
    m = metrics_of([step(0.1, ego(0, neighbours=[neighbour(1, "aggressive", h=0.3)]))])
    assert m["min_h"] == 0.3 and math.isnan(m["min_h0"])
