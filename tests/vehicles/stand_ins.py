"""Test stand-ins for highway-env road objects (not run by pytest: no ``test_`` prefix)."""

import numpy as np


class StandIn:
    """A road object with a position, a heading and a speed, and highway-env's ``direction`` and
    ``velocity`` properties computed from them."""

    def __init__(self, x=0.0, y=0.0, heading=0.0, speed=0.0):
        self.position = np.array([x, y], dtype=float)
        self.heading, self.speed = heading, speed

    @property
    def direction(self):
        return np.array([np.cos(self.heading), np.sin(self.heading)])

    @property
    def velocity(self):
        return self.speed * self.direction
