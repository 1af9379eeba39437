"""Benchmark: loading + fabrication solid + scale axis for a 50k-triangle character (issue 3's target).

A synthetic skinned character (``sdfjoint.synthetic.skinned_cylinder`` with enough segments and
rings for about 50,000 triangles) is scaled to 150 mm and built at 0.1 mm voxels; the real models
in ../shared/models are measured too when present. Prints seconds per stage and peak memory.

    .venv/bin/python benchmarks/bench_solid.py [--voxel 0.1] [--height 150]
"""

from __future__ import annotations

import argparse
import resource
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def run(path: Path, voxel: float, height: float) -> dict:
    from sdfjoint.mesh.query import MeshQuery
    from sdfjoint.solid.fabrication import build_fabrication_grid
    from sdfjoint.io.load import load_skinned
    from sdfjoint.rig.locate import exposed_faces
    from sdfjoint.solid.scale_axis import scale_axis

    t = {}
    t0 = time.perf_counter()
    mesh = load_skinned(path, height=height)
    t["load"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    fab = build_fabrication_grid(mesh.vertices, mesh.faces, voxel=voxel)
    t["fabrication grid"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    query = MeshQuery(mesh.vertices, exposed_faces(mesh.vertices, mesh.faces, fab.grid))
    axis = scale_axis(fab.grid, query)
    t["scale axis"] = time.perf_counter() - t0
    t["total"] = sum(t.values())
    return {"triangles": len(mesh.faces), "seconds": t, "axis_points": len(axis.points),
            "bricks": fab.grid.n_bricks}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--voxel", type=float, default=0.1)
    ap.add_argument("--height", type=float, default=150.0)
    a = ap.parse_args()
    from sdfjoint.synthetic import skinned_cylinder

    with tempfile.TemporaryDirectory() as tmp:
        # warm numba's on-disk cache on a small file first
        small = skinned_cylinder(Path(tmp) / "small.glb", n_links=3)
        run(small, 0.3, 45.0)
        big = skinned_cylinder(Path(tmp) / "big.glb", n_links=6, radius=12.0, length=150.0,
                               segments=256, rings_per_link=16)
        cases = [("synthetic 50k", big)]
        models = HERE.parent.parent / "shared" / "models"
        cases += [(p.name, p) for p in sorted(models.glob("*.glb"))]
        for name, path in cases:
            r = run(path, a.voxel, a.height)
            st = ", ".join(f"{k} {v:.2f}" for k, v in r["seconds"].items())
            print(f"{name:22s} {r['triangles']:6d} triangles, voxel {a.voxel} mm: {st} s; "
                  f"{r['bricks']} bricks, {r['axis_points']} axis points; "
                  f"peak so far {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB",
                  flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
