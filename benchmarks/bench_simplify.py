"""Benchmark: simplifying a print mesh with a bounded error, library against library.

Each part of a print (an STL that ``sdfjoint carve`` wrote) is simplified on its own by each
candidate at each error bound, and the result is measured, not assumed:

* time (seconds, one process, after a warm-up on a small part);
* triangles after (and the ratio to before);
* the distance between the simplified and the raw surface: largest and mean over dense samples,
  both ways (a Hausdorff estimate; ``sdfjoint.mesh.simplify.surface_deviation``);
* topology: every part closed, manifold and oriented (``sdfjoint.checks.parts.mesh_defects``), the same
  Euler characteristic as before, and the smallest gap between parts.

    .venv/bin/python benchmarks/bench_simplify.py PRINT.stl [--errors 0.02 0.05] [--json out.json]

Candidates: sdfjoint's own edge collapses (``sdfjoint.mesh.simplify._collapse_part``, what the carve
uses), meshoptimizer (``simplify`` with an absolute error target) and manifold3d
(``Manifold.simplify(tolerance)``, the carve's fallback); the last two are optional imports.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np


def _parts(mesh):
    labels, n = mesh.face_components()
    return [mesh.submesh(labels == k) for k in range(n)]


def _meshopt(v, f, err):
    import meshoptimizer as mo

    idx = np.ascontiguousarray(f, dtype=np.uint32).ravel()
    pos = np.ascontiguousarray(v, dtype=np.float32)
    dst = np.empty_like(idx)
    n = mo.simplify(dst, idx, pos, target_index_count=0, target_error=float(err),
                    options=mo.SIMPLIFY_ERROR_ABSOLUTE)
    out = dst[:n].reshape(-1, 3).astype(np.int64)
    used = np.unique(out)
    remap = np.full(len(v), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return v[used], remap[out]


def _manifold(v, f, err):
    import manifold3d as m3

    mesh = m3.Mesh(vert_properties=np.ascontiguousarray(v, dtype=np.float32),
                   tri_verts=np.ascontiguousarray(f, dtype=np.uint32))
    out = m3.Manifold(mesh).simplify(float(err)).to_mesh()
    return np.asarray(out.vert_properties[:, :3], dtype=np.float64), np.asarray(out.tri_verts, dtype=np.int64)


def _sdfjoint(v, f, err):
    from sdfjoint.mesh.simplify import _collapse_part

    return _collapse_part(v, f, err)


CANDIDATES = {"sdfjoint": _sdfjoint, "meshoptimizer": _meshopt, "manifold3d": _manifold}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("mesh", help="a print written by sdfjoint carve (.stl or .3mf)")
    ap.add_argument("--errors", type=float, nargs="+", default=[0.02, 0.05])
    ap.add_argument("--d", type=float, default=0.3, help="clearance d of the carve (mm)")
    ap.add_argument("--voxel", type=float, default=0.2, help="voxel of the carve (mm)")
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    from sdfjoint.mesh.extract import PrintMesh
    from sdfjoint.mesh.simplify import surface_deviation
    from sdfjoint.checks.parts import mesh_defects, min_gaps
    from sdfjoint.checks.files import read_print_mesh

    raw = read_print_mesh(a.mesh)
    parts = _parts(raw)
    print(f"{a.mesh}: {len(raw.faces)} triangles in {len(parts)} parts")
    rows = []
    small = parts[int(np.argmin([len(p.faces) for p in parts]))]
    for name, fn in CANDIDATES.items():
        try:
            fn(small.vertices, small.faces, a.errors[0])  # warm-up (imports, first call)
        except ImportError as exc:
            print(f"{name}: not installed ({exc})")
            continue
        for err in a.errors:
            t = time.perf_counter()
            out = [fn(p.vertices, p.faces, err) for p in parts]
            took = time.perf_counter() - t
            simp = [PrintMesh(v, f) for v, f in out]
            tris = sum(len(s.faces) for s in simp)
            dev = [surface_deviation(s, p, window=4 * err, samples=200_000 // len(parts) + 2000)
                   for s, p in zip(simp, parts)]
            worst = max(x["max_mm"] for x in dev)
            mean = float(np.mean([x["mean_mm"] for x in dev]))
            closed = all(not mesh_defects(s)[0].any() and not mesh_defects(s)[1].any() for s in simp)
            euler = all(len(s.vertices) - len(s.faces) // 2 == len(p.vertices) - len(p.faces) // 2
                        for s, p in zip(simp, parts))
            gap = min_gaps([s for s in simp], within=a.d + 2 * a.voxel, cell=max(a.d + 2 * a.voxel, 8 * a.voxel))[0]
            row = {"library": name, "max_error_mm": err, "seconds": round(took, 3), "triangles": tris,
                   "ratio": round(tris / len(raw.faces), 4), "deviation_max_mm": round(worst, 4),
                   "deviation_mean_mm": round(mean, 5), "closed_manifold": closed, "same_euler": euler,
                   "min_gap_mm": (round(gap, 4) if np.isfinite(gap) else None)}
            rows.append(row)
            print(f"{name:14s} error {err:g} mm: {took:6.2f} s, {tris:9d} triangles ({100 * row['ratio']:.1f}%), "
                  f"deviation max {worst:.4f} mean {mean:.5f} mm, closed+manifold {closed}, same Euler {euler}, "
                  f"smallest gap {row['min_gap_mm']}")
    if a.json:
        Path(a.json).write_text(json.dumps({"mesh": str(a.mesh), "raw_triangles": int(len(raw.faces)),
                                            "parts": len(parts), "rows": rows}, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
