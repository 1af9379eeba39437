"""Benchmark: characters of many overlapping rigid pieces against OpenVDB's level set.

For each model and voxel size, each side in a fresh subprocess (so peak memory
is per run), on the same loaded and welded triangles (``load_skinned`` at
``--height``):

* ``sdfjoint``: ``build_fabrication_grid`` (the fabrication solid, §3.1) plus
  ``segment`` (links and transitions, §5.1), after a warm-up of both on the
  same model at a coarse voxel in the same process (numba's cached kernels are
  loaded then, not timed);
* the floor: pyopenvdb ``FloatGrid.createLevelSetFromPolygons`` (3-voxel half
  width) of the same triangles at the same voxel, after a warm-up call at a
  coarse voxel.

Models: the synthetic robot of ``sdfjoint.synthetic.skinned_robot`` (plain and
Draco-compressed, written to a temporary folder) and, when present,
``../shared/models/RobotExpressive.glb``.

Usage::

    .venv/bin/python benchmarks/bench_pieces.py [--voxels 0.2 0.1] [--height 150] [--edge 1.5] [--models X.glb ...]

Prints a table and writes ``benchmarks/pieces_results.json``.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
SHARED = HERE.parent.parent / "shared" / "models"


def _peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def one(model: str, voxel: float, height: float, what: str) -> dict:
    import numpy as np

    from sdfjoint.io.load import load_skinned

    mesh = load_skinned(model, height=height)
    warm = max(1.0, 8 * voxel)
    if what == "floor":
        from sdfjoint.grid.sparse import import_openvdb

        vdb = import_openvdb("the benchmark floor")
        pts = np.ascontiguousarray(mesh.vertices, dtype=np.float32)
        tris = np.ascontiguousarray(mesh.faces, dtype=np.uint32)

        def level_set(h: float):
            return vdb.FloatGrid.createLevelSetFromPolygons(
                pts, triangles=tris, transform=vdb.createLinearTransform(voxelSize=h), halfWidth=3.0)

        level_set(warm)
        t = time.perf_counter()
        g = level_set(voxel)
        t_ls = time.perf_counter() - t
        return {"what": what, "seconds": {"level set": t_ls, "total": t_ls},
                "active_voxels": int(g.activeVoxelCount()), "peak_mb": _peak_mb(),
                "triangles": int(len(mesh.faces))}

    from sdfjoint.solid.fabrication import build_fabrication_grid
    from sdfjoint.rig.segment import segment

    build_fabrication_grid(mesh.vertices, mesh.faces, voxel=warm)
    segment(mesh)
    t = time.perf_counter()
    fab = build_fabrication_grid(mesh.vertices, mesh.faces, voxel=voxel)
    t_fab = time.perf_counter() - t
    t = time.perf_counter()
    seg = segment(mesh)
    t_seg = time.perf_counter() - t
    return {"what": what,
            "seconds": {"fabrication grid": t_fab, "segment": t_seg, "total": t_fab + t_seg},
            "fab_stages": {k: round(v, 3) for k, v in fab.timings.items()},
            "bricks": int(fab.n_bricks), "faces_used": int(fab.n_faces_used),
            "faces_clean": int(fab.n_faces_clean), "pairs": int(fab.n_pairs),
            "links": int(mesh.n_links), "transitions_kept": len(seg.kept),
            "peak_mb": _peak_mb(), "triangles": int(len(mesh.faces))}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--voxels", type=float, nargs="+", default=[0.2, 0.1])
    ap.add_argument("--height", type=float, default=150.0)
    ap.add_argument("--out", default=str(HERE / "pieces_results.json"))
    ap.add_argument("--edge", type=float, default=1.5, help="facet size of the synthetic robot (glTF units)")
    ap.add_argument("--models", nargs="*", default=None, help="other .glb files to add")
    ap.add_argument("--one", nargs=3, metavar=("MODEL", "VOXEL", "WHAT"), help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.one:
        print(json.dumps(one(a.one[0], float(a.one[1]), a.height, a.one[2])))
        return 0
    from sdfjoint.synthetic import skinned_robot

    tmp = Path(tempfile.mkdtemp(prefix="bench_pieces_"))
    models = [skinned_robot(tmp / "synthetic_robot.glb", edge=a.edge)]
    try:
        models.append(skinned_robot(tmp / "synthetic_robot_draco.glb", edge=a.edge, draco=True))
    except ImportError:
        print("DracoPy missing: the Draco variant is left out", file=sys.stderr)
    if (SHARED / "RobotExpressive.glb").exists():
        models.append(SHARED / "RobotExpressive.glb")
    models += [Path(m) for m in a.models or []]
    rows = []
    print(f"{'model':28s} {'voxel':>6s} {'tris':>7s} {'floor s':>8s} {'fab s':>7s} {'seg s':>6s} "
          f"{'ours s':>7s} {'ratio':>6s} {'peak MB ours/floor':>19s}", flush=True)
    for m in models:
        for v in a.voxels:
            row = {"model": Path(m).name, "voxel": v, "height": a.height}
            for what in ("floor", "sdfjoint"):
                p = subprocess.run([sys.executable, __file__, "--height", str(a.height), "--one",
                                    str(m), str(v), what], capture_output=True, text=True)
                if p.returncode != 0:
                    row[what] = {"error": p.stderr.strip().splitlines()[-1:]}
                    continue
                row[what] = json.loads(p.stdout.strip().splitlines()[-1])
            f, s = row.get("floor", {}), row.get("sdfjoint", {})
            if "seconds" in f and "seconds" in s:
                row["ratio"] = s["seconds"]["total"] / f["seconds"]["total"]
                print(f"{row['model']:28s} {v:6.3f} {s['triangles']:7d} {f['seconds']['total']:8.2f} "
                      f"{s['seconds']['fabrication grid']:7.2f} {s['seconds']['segment']:6.2f} "
                      f"{s['seconds']['total']:7.2f} {row['ratio']:6.2f} "
                      f"{s['peak_mb']:9.0f}/{f['peak_mb']:.0f}\n    fabrication stages: "
                      + ", ".join(f"{k} {x:.2f}" for k, x in s["fab_stages"].items()), flush=True)
            else:
                print(f"{row['model']} voxel {v}: {row}", flush=True)
            rows.append(row)
    Path(a.out).write_text(json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
