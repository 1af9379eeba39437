"""Each printed part's topology (as Manifold's tests check theirs): one closed surface whose
Euler characteristic V − E + F = 2 − 2g gives the genus the joint's geometry has."""

import numpy as np
import pytest

import sdfjoint
from sdfjoint.joints.settings import JointSpec
from sdfjoint.pipeline import CarveSettings
from sdfjoint.synthetic import skinned_cylinder


def _euler_and_shells(faces: np.ndarray) -> tuple[int, int]:
    """χ = V − E + F of a triangle surface, and its number of edge-connected shells."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    used = np.unique(faces)
    edges = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    e = np.unique(edges, axis=0)
    remap = np.searchsorted(used, e)
    n = len(used)
    graph = coo_matrix((np.ones(len(e)), (remap[:, 0], remap[:, 1])), shape=(n, n))
    shells = connected_components(graph, directed=False)[0]
    return int(n - len(e) + len(faces)), int(shells)


@pytest.fixture(scope="module")
def chain(tmp_path_factory):
    return skinned_cylinder(tmp_path_factory.mktemp("topo") / "chain.glb", n_links=2, radius=4.0, length=24.0)


@pytest.mark.parametrize("kind, genus", [("ball", 0), ("hinge", 1)])
def test_every_part_is_one_closed_surface_of_its_joints_genus(chain, kind, genus):
    """A ball's child (ball and neck) and parent (socket open to the outside) have no handle;
    a hinge's pin joins the fork's two prongs and the knuckle's ring goes round it: genus 1 each."""
    res = sdfjoint.carve(chain, CarveSettings(height=24.0, voxel=0.1, max_error=0.0,
                                              default_joint=JointSpec(type=kind)))
    assert not res.failed, res.checks.failed
    assert [j.accepted for j in res.joints] == [True]
    parts = res.parts
    assert len(parts) == 2
    for p in parts:
        chi, shells = _euler_and_shells(np.asarray(p.faces))
        assert shells == 1
        assert chi == 2 - 2 * genus
