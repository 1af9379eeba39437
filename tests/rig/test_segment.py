"""Rigid segmentation and transitions (§5.1) on generated skinned meshes."""

import dataclasses

import numpy as np
import pytest

from sdfjoint.errors import SettingsError
from sdfjoint.io.load import load_skinned
from sdfjoint.rig.segment import segment
from sdfjoint.synthetic import skinned_cylinder, skinned_star


@pytest.fixture(scope="module")
def cylinder(tmp_path_factory):
    path = skinned_cylinder(tmp_path_factory.mktemp("seg") / "cyl.glb", n_links=3, length=30.0)
    return load_skinned(path, height=30.0)


def test_chain_cylinder_gives_two_circular_transitions(cylinder):
    seg = segment(cylinder)
    assert len(seg.transitions) == 2 and len(seg.kept) == 2
    ring = 30.0 / 3 / 8  # ring spacing of the generated mesh
    for t, boundary in zip(sorted(seg.kept, key=lambda t: t.center[2]), (10.0, 20.0)):
        assert cylinder.link_parent[t.child] == t.parent  # m is the parent of o
        assert abs(t.center[2] - boundary) <= ring
        assert np.hypot(*t.center[:2]) < 1e-6
        # oriented from the root (bottom) towards the leaves (top)
        assert t.normal @ [0, 0, 1] > 0.999
        assert t.ratio < 1.01  # points on a circle: λ3 == λ2


def test_every_vertex_goes_to_its_max_weight_link(cylinder):
    seg = segment(cylinder)
    assert np.array_equal(seg.labels, np.argmax(cylinder.weights, axis=1))
    assert seg.link_vertex_counts.sum() == len(cylinder.vertices)


def test_partial_loop_is_filtered_as_degenerate(cylinder):
    v = cylinder.vertices
    w = np.zeros((len(v), 2), dtype=np.float32)
    strip = (v[:, 0] > 0) & (np.abs(v[:, 1]) < 1.5) & (v[:, 2] > 5) & (v[:, 2] < 25)
    w[strip, 1] = 1
    w[~strip, 0] = 1
    m = dataclasses.replace(cylinder, weights=w, link_names=["a", "b"],
                            link_parent=np.array([-1, 0]), link_node=np.array([0, 1]))
    seg = segment(m, degeneracy_factor=3.75)
    assert len(seg.transitions) == 1
    t = seg.transitions[0]
    assert not t.kept and "degenerate" in t.reason
    assert t.ratio >= 3.75
    # a permissive factor keeps it
    assert segment(m, degeneracy_factor=t.ratio * 1.1).transitions[0].kept


def test_branches_and_repeatable_ambiguous_order(tmp_path):
    m = load_skinned(skinned_star(tmp_path / "star.glb", arms=3, links_per_arm=2), height=60.0)
    a = segment(m, seed=1)
    b = segment(m, seed=1)
    assert [(t.parent, t.child) for t in a.transitions] == [(t.parent, t.child) for t in b.transitions]
    assert len(a.kept) >= 6  # hub-arm and arm-arm transitions of three arms
    depth = m.link_depth()
    for t in a.transitions:
        assert depth[t.parent] <= depth[t.child]


def test_bad_degeneracy_factor(cylinder):
    with pytest.raises(SettingsError):
        segment(cylinder, degeneracy_factor=0.5)


@pytest.fixture(scope="module")
def robot(tmp_path_factory):
    from sdfjoint.synthetic import skinned_robot

    return load_skinned(skinned_robot(tmp_path_factory.mktemp("seg") / "robot.glb"), height=150.0)


def test_contact_transitions_point_from_parent_into_child(robot):
    """Rigid pieces meet by overlapping: n must still point from m into o (§5.1's s)."""
    seg = segment(robot)
    contact = [t for t in seg.kept if t.source == "contact"]
    assert len(contact) >= 10
    for t in contact:
        child = robot.vertices[seg.labels == t.child].mean(axis=0)
        parent = robot.vertices[seg.labels == t.parent].mean(axis=0)
        assert (child - t.center) @ t.normal > 0, robot.link_names[t.child]
        assert (parent - t.center) @ t.normal < (child - t.center) @ t.normal
        assert not t.flipped  # the edge ends' votes already agree with the child's centroid


def test_mirrored_limbs_get_mirrored_transitions(robot):
    """The robot is mirror-symmetric in x: each .L transition mirrors its .R twin."""
    seg = segment(robot)
    names = robot.link_names
    by_child = {names[t.child]: t for t in seg.kept}
    mirror = np.array([-1.0, 1.0, 1.0])
    pairs = [(n, n[:-2] + ".R") for n in by_child if n.endswith(".L") and n[:-2] + ".R" in by_child]
    assert len(pairs) >= 5
    for left, right in pairs:
        tl, tr = by_child[left], by_child[right]
        assert np.allclose(tl.center * mirror, tr.center, atol=0.2), left
        assert tl.normal * mirror @ tr.normal > 0.95, left


@pytest.fixture(scope="module")
def humanoid(tmp_path_factory):
    from sdfjoint.synthetic import skinned_humanoid

    path = skinned_humanoid(tmp_path_factory.mktemp("seg") / "human.glb", naming="mixamo", thighs_touch=False)
    return load_skinned(path, height=170.0)


def test_split_limb_borders_merge_into_one_transition(humanoid):
    """An upper arm bordering its clavicle and the chest gets one transition from the union (issue 11, 2)."""
    seg = segment(humanoid)
    names = humanoid.link_names
    arms = [t for t in seg.kept if names[t.child].endswith(("LeftArm", "RightArm"))]
    assert len(arms) == 2
    for t in arms:
        assert t.source == "merged" and t.ratio < seg.degeneracy_factor
        assert len(t.merged_from) >= 2
        pieces = [p for p in seg.transitions if p.source != "merged"
                  and (min(p.parent, p.child), max(p.parent, p.child)) in t.merged_from]
        assert pieces and all(not p.kept and "merged into" in p.reason for p in pieces)
        # each piece alone was filtered; the union has all their points
        assert len(t.points) == sum(len(p.points) for p in pieces)
        # n points down the arm, away from the body's midline
        assert t.normal[0] * np.sign(t.center[0]) > 0.5
    left, right = sorted(arms, key=lambda t: t.center[0])
    assert np.allclose(left.center * [-1, 1, 1], right.center, atol=0.3)


def test_merged_pieces_serve_one_transition(humanoid):
    seg = segment(humanoid)
    seen = [p for t in seg.transitions if t.source == "merged" and t.kept for p in t.merged_from]
    assert len(seen) == len(set(seen)) > 0
