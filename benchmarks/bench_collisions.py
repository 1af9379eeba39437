"""§5.4 collision resolution against the naive strategy (remove joints until no collision).

Synthetic cases (0.15 mm voxels, built with the helpers of tests/test_collisions.py): a tapering
tail-like chain and a hand-like palm with four three-knuckle fingers; and, with ``--models``, both
shared characters at 150 mm through the whole pipeline. Prints joints before and after, joints
excluded, shrinks and resets, and the resolution time next to the naive strategy's.

    .venv/bin/python benchmarks/bench_collisions.py [--models ../shared/models]
"""
import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests"))
from test_collisions import A_MIN, D, SPEC, VOX, assert_no_overlap, cone_grid, hull_at, place_chain  # noqa: E402

import sdfjoint.carving.collisions as C  # noqa: E402
from sdfjoint.carving.hulls import JointHull  # noqa: E402
from sdfjoint.grid.sparse import SparseGrid  # noqa: E402
from sdfjoint.joints import design_joint  # noqa: E402
from sdfjoint.rig.locate import JointLocation  # noqa: E402


def report(name, grid, hulls):
    t = time.perf_counter()
    res = C.resolve_on_grid(grid, hulls, [SPEC] * len(hulls), d=D, a_min=A_MIN)
    dt = time.perf_counter() - t
    t = time.perf_counter()
    naive = C.naive_on_grid(grid, hulls, [SPEC] * len(hulls), d=D)
    dtn = time.perf_counter() - t
    assert_no_overlap(grid, res.hulls)
    print(f"{name}: {len(hulls)} joints, {res.groups} groups; resolution keeps {len(res.kept)} "
          f"(excluded {len(res.excluded)}, {res.shrinks} shrinks, {res.resets} resets, {dt:.1f} s); "
          f"naive keeps {len(naive)} ({dtn:.1f} s)")
    for o in res.joints:
        print(f"   joint {o.index}: r_max {o.r_max_initial:.2f} -> {o.r_max:.2f}  A {o.min_area_initial:.1f} -> "
              f"{o.min_area:.1f}  {o.status} {o.group or ''} {o.reason[:90]}")


def tail_case():
    """Tapering cone 5.2 -> 3.3 mm over 40 mm, 5 joints, neighbours overlapping by 0.8 mm."""
    tail = cone_grid(5.2, 3.3, 40.0)
    zs = place_chain(tail, 5.0, 5, overlap=0.8)
    report("tail", tail, [hull_at(tail, z) for z in zs])


def hand_case():
    """A palm with 4 fingers (radii 4.0-3.7 mm), 3 knuckles each at spacings 7.0-8.2 mm."""
    xs = [-13.5, -4.5, 4.5, 13.5]
    rf = [4.0, 3.9, 3.8, 3.7]
    sp = [8.2, 7.6, 7.0, 7.9]
    x = np.arange(-20, 20 + 1e-9, VOX)
    y = np.arange(-6, 6 + 1e-9, VOX)
    z = np.arange(-14, 34 + 1e-9, VOX)
    X, Y, Z = np.meshgrid(x, y, z, indexing="ij")
    q = np.stack([np.abs(X) - 18, np.abs(Y) - 4.5, np.abs(Z + 6) - 6], -1)
    sdf = np.linalg.norm(np.maximum(q, 0), axis=-1) + np.minimum(q.max(-1), 0)
    for xf, r in zip(xs, rf):
        zc = np.clip(Z, 0, 30)
        sdf = np.minimum(sdf, np.sqrt((X - xf) ** 2 + Y ** 2 + (Z - zc) ** 2) - r)
    hand = SparseGrid.from_dense(sdf, (x[0], y[0], z[0]), VOX, 3 * VOX)
    hulls = []
    for xf, r, s in zip(xs, rf, sp):
        for k in range(3):
            loc = JointLocation(len(hulls), np.array([xf, 0, 7.0 + k * s]), np.array([0, 0, 1.0]), r_max=r,
                                section_radius=r + 2 * VOX, loop_radius=r)
            hulls.append(JointHull.build(hand, loc, design_joint(SPEC, r, D, a_min=A_MIN)))
    report("hand", hand, hulls)


def models(folder):
    from sdfjoint.pipeline import CarveSettings, run_carve

    orig = C.resolve_on_grid
    info = {}

    def spy(grid, hulls, specs, **kw):
        t = time.perf_counter()
        res = orig(grid, hulls, specs, **kw)
        info["t"] = time.perf_counter() - t
        t = time.perf_counter()
        info["naive"] = C.naive_on_grid(grid, hulls, specs, d=kw["d"])
        info["tn"] = time.perf_counter() - t
        info["res"] = res
        return res

    C.resolve_on_grid = spy
    try:
        for name in ("Fox.glb", "RobotExpressive.glb"):
            rep = run_carve(os.path.join(folder, name), CarveSettings(height=150.0, voxel=0.15)).report
            res = info["res"]
            print(f"{name}: joints before resolution {len(res.joints)}, after {len(res.kept)} "
                  f"(excluded {len(res.excluded)}), groups {res.groups}, shrinks {res.shrinks}, "
                  f"resets {res.resets}, resolution {info['t']:.2f} s; naive keeps {len(info['naive'])} "
                  f"({info['tn']:.2f} s); parts {rep['output']['parts']}, match {rep['output']['parts_match']}")
    finally:
        C.resolve_on_grid = orig


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--models", default=None, help="folder with Fox.glb and RobotExpressive.glb")
    args = ap.parse_args()
    tail_case()
    hand_case()
    if args.models:
        models(args.models)
