"""Every registered joint type through design → hull → carve → motion → rebuild (§5.2–5.4).

A test-only ``pin`` type (a cylinder turning in a cylindrical hole about n) is
registered here to show that a new joint design is one class plus one
registry line: it has no compiled hull, so the carve samples its
``local_hull_sdf`` on the zone's lattice.
"""

import math
from dataclasses import dataclass

import numpy as np
import pytest
from scipy import ndimage

from sdfjoint.carving.hulls import JointHull, carve
from sdfjoint.checks.audit import joint_description, rebuild_joint
from sdfjoint.checks.motion import check_joint_motion
from sdfjoint.errors import SettingsError
from sdfjoint.grid.labels import components
from sdfjoint.joints import design_joint, joint_type, joint_type_names, register_joint
from sdfjoint.joints.registry import KERNEL_SAMPLED, Joint, unregister_joint
from sdfjoint.joints.settings import JointSpec
from sdfjoint.rig.locate import JointLocation

from fixtures.grids import capped_cylinder

VOX = 0.1
RADIUS = 5.0
LENGTH = 24.0
D = 0.3


@dataclass(kw_only=True)
class Pin(Joint):
    """A pin of radius p = 0.4 r_max in a hole of radius p + d and depth L = 0.6 r_max below z = 0.

    The parent keeps ``{z <= 0}`` minus the hole, the child ``{z >= d}`` plus the
    pin down to ``−L + d``; it turns freely about n and slides out along +n.
    """

    kernel = KERNEL_SAMPLED

    @property
    def p(self) -> float:
        return 0.4 * self.r_max

    @property
    def depth(self) -> float:
        return 0.6 * self.r_max

    @classmethod
    def design(cls, spec, r_max, d, *, a_min, bump_radius, bumps):
        j = cls(r_max=float(r_max), d=float(d))
        j.areas = (math.pi * j.p ** 2, math.pi * (r_max ** 2 - (j.p + d) ** 2), math.pi * r_max ** 2)
        j.feasible = j.min_area >= a_min
        j.reason = "" if j.feasible else "too weak"
        return j

    def local_hull_sdf(self, x, y, z):
        rho = np.hypot(x, y)
        hole = np.maximum(rho - (self.p + self.d), -self.depth - z)
        parent = np.maximum(z, -hole)
        child = np.minimum(self.d - z, np.maximum(rho - self.p, (self.d - self.depth) - z))
        return np.maximum(-parent, -child)

    def zone_z_lo(self, radius):
        return -(self.depth + self.d)

    def zone_radius(self):
        return self.p + 2 * self.d

    def zone_z_top(self, radius):
        return self.d

    def child_point(self, center, n):
        return np.asarray(center, dtype=np.float64) + (self.d + 0.5 * self.p) * np.asarray(n)

    def parent_point(self, center, n, r_max):
        n = np.asarray(n, dtype=np.float64)
        side = np.cross(n, [1.0, 0, 0] if abs(n[0]) < 0.9 else [0, 1.0, 0])
        side /= np.linalg.norm(side)
        return np.asarray(center) - 0.3 * r_max * n + (0.5 * (self.p + self.d) + 0.35 * r_max) * side

    def range_rotations(self, a, n, f, step):
        from sdfjoint.joints.frame import rotation_about

        turns = np.linspace(-0.5 * math.pi, 0.5 * math.pi, 7)
        return np.array([rotation_about(np.asarray(n), t) for t in turns]), np.zeros((0, 3, 3))

    def capture_play(self, w, a, n, f):
        w = np.asarray(w, dtype=np.float64).reshape(-1, 3)
        wn = w @ np.asarray(n)
        side = np.sqrt(np.maximum(1 - wn * wn, 0.0))
        lateral = np.where(side > 1e-9, self.d / np.maximum(side, 1e-300), np.inf)
        return np.where(wn > 0, lateral, np.minimum(lateral, self.d / np.maximum(-wn, 1e-300)))


@pytest.fixture
def pin():
    register_joint("pin")(Pin)
    yield Pin
    unregister_joint("pin")


@pytest.fixture(scope="module")
def cylinder():
    return capped_cylinder(VOX, RADIUS, LENGTH)[0]


def test_the_paper_joints_are_registered_and_unknown_names_are_refused():
    assert joint_type_names()[:2] == ("ball", "hinge")
    with pytest.raises(SettingsError, match="unknown joint type 'pin'; known: ball, hinge, deep_hinge, none"):
        joint_type("pin")
    with pytest.raises(ValueError, match="registered already"):
        register_joint("ball")(Pin)


@pytest.mark.parametrize("name", [*joint_type_names(), "pin"])
def test_every_type_designs_carves_moves_and_rebuilds(cylinder, pin, name):
    grid = cylinder
    spec = JointSpec(type=name, gamma_f_deg=30.0, gamma_b_deg=30.0)
    j = design_joint(spec, RADIUS, D, a_min=10.0, bump_radius=0.0)
    assert type(j) is joint_type(name) and j.type == name
    assert j.feasible, j.reason
    loc = JointLocation(0, np.array([0, 0, LENGTH / 2]), np.array([0, 0, 1.0]), r_max=RADIUS,
                        section_radius=RADIUS + 2 * VOX, loop_radius=RADIUS)
    hull = JointHull.build(grid, loc, j)
    out = carve(grid, [hull])
    comps = components(out)
    assert comps.count == 2
    child, parent = comps.body_of_points(np.array([hull.child_point(), hull.parent_point()]))
    assert child != parent and min(child, parent) >= 0
    # the gap between the parts is the clearance, less one voxel at most
    vals = out.dense((0, 0, 0), out.shape)
    lab, n = ndimage.label(vals < 0)
    assert n == 2
    gap = ndimage.distance_transform_edt(lab != 1)[lab == 2].min() * VOX
    assert gap >= D - VOX
    # the child turns through its range without running into its parent
    mo = check_joint_motion(out, comps, hull, voxel=VOX)
    assert mo.separated and mo.range_ok and mo.capture_ok, mo.reason
    if name != "pin":  # the pin has no stop: nothing lies beyond its range
        assert mo.beyond_ok
    # written to the report and rebuilt by its type, it is the same joint (to the report's
    # 6 decimals) with the same hull
    desc = joint_description(hull)
    assert desc["type"] == name
    again = rebuild_joint(desc["type"], desc["params"])
    assert type(again) is type(j) and again.report_fields() == j.report_fields()
    pts = loc.center + np.random.default_rng(0).uniform(-RADIUS, RADIUS, size=(2000, 3))
    rebuilt = JointHull(loc, again, hull.zone, hull.bumps, hull.bumps_dropped)
    assert np.abs(rebuilt.sdf(pts) - hull.sdf(pts)).max() < 1e-5


def test_the_sampled_hull_reads_back_the_types_own_sdf(cylinder, pin):
    j = design_joint(JointSpec(type="pin"), RADIUS, D, a_min=10.0)
    loc = JointLocation(0, np.array([0, 0, LENGTH / 2]), np.array([0, 0, 1.0]), r_max=RADIUS,
                        section_radius=RADIUS + 2 * VOX, loop_radius=RADIUS)
    hull = JointHull.build(cylinder, loc, j)
    a, n, f = hull.frame()
    rng = np.random.default_rng(1)
    q = rng.uniform([-3, -3, -3.2], [3, 3, 0.2], size=(4000, 3))
    pts = loc.center + q[:, :1] * f + q[:, 1:2] * a + q[:, 2:] * n
    exact = j.local_hull_sdf(q[:, 0], q[:, 1], q[:, 2])
    inside_zone = np.hypot(q[:, 0], q[:, 1]) < RADIUS - 1.0
    # trilinear on the zone's lattice: exact to a fraction of its step where the hull is smooth
    err = np.abs(hull.sdf(pts) - exact)[inside_zone & (np.abs(exact) < 1.0)]
    assert np.quantile(err, 0.95) < 0.5 * hull.zone.step
