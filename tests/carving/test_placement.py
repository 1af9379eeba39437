"""The smallest height a too weak joint is designed at (issue 11, 5), and the summary's height line."""

import pytest

from sdfjoint.carving.placement import MAX_SCALE, smallest_height
from sdfjoint.joints import design_joint
from sdfjoint.joints.settings import JointSpec
from sdfjoint.summary import _height_lines

D, A_MIN, RB = 0.3, 10.0, 0.7


def _designed(r_max: float) -> bool:
    return design_joint(JointSpec(), r_max, D, a_min=A_MIN, bump_radius=RB).feasible


@pytest.mark.parametrize("r_max", [1.0, 2.5, 3.4])
def test_smallest_height_is_where_the_design_starts_to_succeed(r_max):
    height = 150.0
    assert not _designed(r_max)  # too weak or infeasible at this height
    h = smallest_height(JointSpec(), r_max, height, D, A_MIN, RB)
    assert h is not None and h > height
    assert _designed(r_max * h / height)
    assert not _designed(r_max * 0.98 * h / height)


def test_no_height_for_a_joint_thinner_than_the_clearance_at_every_scale():
    r_max = 0.9 * D / MAX_SCALE
    assert smallest_height(JointSpec(), r_max, 150.0, D, A_MIN, RB) is None


def test_height_line_counts_the_joints_each_height_builds():
    rep = {"settings": {"height_mm": 150.0},
           "joints": [{"accepted": True}, {"accepted": False, "min_height_mm": 180.0},
                      {"accepted": False, "min_height_mm": 400.0}, {"accepted": False}]}
    (line,) = _height_lines(rep, built=1)
    assert "150 mm → 1" in line and "180 mm → 2" in line and "300 mm → 2" in line
    assert "400" not in line  # beyond twice the height
    assert _height_lines({"settings": {"height_mm": 150.0}, "joints": [{"accepted": True}]}, built=1) == []
