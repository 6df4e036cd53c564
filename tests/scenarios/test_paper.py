"""Regression test of the paper reproduction (docs/design.md §1): pins the qualitative outcome."""

import numpy as np
import pytest

from trustcbf_highway.errors import ConfigError
from trustcbf_highway.scenarios.paper import PaperConfig, run_paper_scenario


@pytest.mark.parametrize("layout", ["head_on", "behind"])
def test_trust_tuned_agents_reach_goals_safely(layout):
    res = run_paper_scenario(mode="trust", layout=layout)
    assert res.goal_reached.all(), res.summary()
    assert res.min_h >= -1e-6, res.summary()


def test_fixed_small_alpha_result_is_reported_and_safe():
    res = run_paper_scenario(mode="fixed", alpha=0.8, layout="head_on")
    assert res.min_h >= -1e-6
    assert np.nanmax(res.alpha) == pytest.approx(0.8)
    s = res.summary()
    assert s["mode"] == "fixed" and 0 <= s["goals_reached"] <= 3


def test_plot_writes_a_figure(tmp_path):
    res = run_paper_scenario(mode="trust", duration=1.0)
    path = tmp_path / "paper.png"
    res.plot(path)
    assert path.stat().st_size > 10_000


def test_bad_config():
    with pytest.raises(
        ConfigError, match=r"unknown key 'lay_out' in PaperConfig; did you mean 'layout'"
    ):
        run_paper_scenario({"lay_out": "x"})
    with pytest.raises(ConfigError, match="rho_d_bar must be in"):
        PaperConfig(rho_d_bar=1.0)
