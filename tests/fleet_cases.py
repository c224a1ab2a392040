"""Shared configurations for the safety-filter tests."""

import numpy as np

from safeswarm.graph import adjacency
from safeswarm.ocean import UniformFlow


class Divergent:
    """1 m/s eastward for x > 0 and westward for x < 0: pairs across x = 0 are torn apart."""

    domain = UniformFlow().domain

    def velocity(self, t, xy):
        return np.column_stack([np.sign(xy[:, 0]), np.zeros(len(xy))])

    def is_land(self, xy):
        return np.zeros(len(xy), bool)


def links_lost(traj, r_com: float) -> int:
    """Number of threshold-graph links that exist at one instant and not at the next."""
    adj = adjacency(traj.position.values, r_com)
    return int(np.count_nonzero(adj[:-1] & ~adj[1:]) // 2)
