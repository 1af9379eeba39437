"""sdfjoint.motion: generic range/capture/gap checks of one joint on a carved grid."""

import math
from dataclasses import dataclass

import numpy as np
import pytest

from sdfjoint.carve import JointHull, carve
from sdfjoint.grid import SparseGrid
from sdfjoint.joints import optimize_ball_socket
from sdfjoint.locate import JointLocation
from sdfjoint.motion import JointMotion, check_joint_motion
from sdfjoint.topology import components

VOX = 0.15
R = 3.5
LEN = 10.0


@pytest.fixture(scope="module")
def setup():
    x = np.arange(-R - 1, R + 1 + 1e-9, VOX)
    z = np.arange(-1, LEN + 1 + 1e-9, VOX)
    X, Y, Z = np.meshgrid(x, x, z, indexing="ij")
    dr = np.hypot(X, Y) - R
    dz = np.maximum(-Z, Z - LEN)
    sdf = np.where((dr > 0) & (dz > 0), np.hypot(dr, dz), np.maximum(dr, dz))
    grid = SparseGrid.from_dense(sdf, (x[0], x[0], z[0]), VOX, 3 * VOX)
    loc = JointLocation(0, np.array([0, 0, LEN / 2]), np.array([0, 0, 1.0]), r_max=R,
                        section_radius=R + 2 * VOX, loop_radius=R)
    h = JointHull.build(grid, loc, optimize_ball_socket(R, 0.3, beta=math.radians(10), a_min=0))
    out = carve(grid, [h])
    return grid, h, out, components(out)


@dataclass
class Minimal:
    """A joint type that gives only its range (no capture_play, no contact_radius)."""

    inner: object

    @property
    def d(self):
        return self.inner.d

    def range_rotations(self, a, n, f, step):
        return self.inner.range_rotations(a, n, f, step)

    def child_point(self, center, n):
        return self.inner.child_point(center, n)

    def parent_point(self, center, n, r_max):
        return self.inner.parent_point(center, n, r_max)


def test_a_ball_joint_passes(setup):
    _, h, out, comps = setup
    m = check_joint_motion(out, comps, h)
    assert isinstance(m, JointMotion) and m.ok and m.reason == ""
    d = m.as_dict()
    assert d["ok"] is True and d["n_inside"] == m.n_inside >= 9
    assert m.worst_inside_overlap <= 1.0 < m.least_beyond_overlap


def test_generic_joint_without_play_uses_d(setup):
    """Without capture_play the pulls go d + margin: towards the lip that is too little."""
    _, h, out, comps = setup
    from dataclasses import replace

    m = check_joint_motion(out, comps, replace(h, joint=Minimal(h.joint)))
    assert m.range_ok and m.beyond_ok and m.gap_ok
    assert not m.capture_ok and "capture" in m.reason  # the rim is further than d along n
    m2 = check_joint_motion(out, comps, replace(h, joint=Minimal(h.joint)), capture_margin=6.0)
    assert m2.capture_ok


def test_an_uncarved_body_is_not_separated(setup):
    grid, h, _, _ = setup
    m = check_joint_motion(grid, components(grid), h)
    assert not m.separated and not m.ok and "separate" in m.reason
