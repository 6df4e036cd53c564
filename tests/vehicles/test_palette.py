"""Vehicle colours: highway-env's ego and crash colours, distinct label colours, overrides."""

from __future__ import annotations

import os

import gymnasium as gym
import numpy as np
import pytest
from highway_env.vehicle.graphics import VehicleGraphics

import trustcbf_highway  # noqa: F401
from trustcbf_highway.vehicles.palette import (
    CRASHED_COLOR,
    EGO_COLOR,
    LABEL_COLORS,
    LEGEND,
    matplotlib_color,
)


def test_colours_follow_highway_env():
    assert EGO_COLOR == tuple(VehicleGraphics.EGO_COLOR)
    assert CRASHED_COLOR == tuple(VehicleGraphics.RED)
    assert LABEL_COLORS["indifferent"] == tuple(VehicleGraphics.BLUE)
    colours = [c for _, c in LEGEND]
    assert len(set(colours)) == len(colours) == 5
    assert matplotlib_color((255, 0, 51)) == (1.0, 0.0, 0.2)


@pytest.mark.parametrize(
    "env_id,controller",
    [("trustcbf/merge-v0", "trust-road"), ("trustcbf/intersection-v0", "tactical"),
     ("trustcbf/merge-v0", "idm")],
)  # fmt: skip
def test_every_ego_is_drawn_in_the_ego_colour_and_traffic_in_its_label(env_id, controller):
    env = gym.make(env_id, config={"controller": controller, "vehicles_count": 4})
    env.reset(seed=1)
    road = env.unwrapped.road
    for ego in env.unwrapped.controlled_vehicles:
        assert VehicleGraphics.get_color(ego) == EGO_COLOR
    traffic = [v for v in road.vehicles if getattr(v, "label", None) in LABEL_COLORS]
    assert traffic
    for car in traffic:
        assert VehicleGraphics.get_color(car) == LABEL_COLORS[car.label]
    ego = env.unwrapped.controlled_vehicles[0]
    ego.color = (1, 2, 3)  # RegulatedRoad's yielding colour overrides ...
    assert VehicleGraphics.get_color(ego) == (1, 2, 3)
    del ego.color  # ... until it is deleted
    ego.crashed = True
    assert VehicleGraphics.get_color(ego) == CRASHED_COLOR
    env.close()


def test_the_ego_colour_is_in_a_rendered_frame():
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    env = gym.make("trustcbf/merge-v0", config={"vehicles_count": 2}, render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert np.all(frame == np.array(EGO_COLOR, dtype=np.uint8), axis=-1).sum() > 20
    env.close()
