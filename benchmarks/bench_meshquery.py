"""Benchmark: exact distances of 100k points to an 82k-triangle sphere (MeshQuery.distance).

The query the scale axis and the joints' r_max rest on; it took under 2 s on the 2-core
development machine. Prints the best of a few runs after a warm-up call.

    .venv/bin/python benchmarks/bench_meshquery.py [--repeat 3]
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    import trimesh

    from sdfjoint.mesh.query import MeshQuery

    m = trimesh.creation.icosphere(subdivisions=6, radius=75.0)
    q = MeshQuery(m.vertices, m.faces)
    rng = np.random.default_rng(1)
    dirs = rng.normal(size=(100_000, 3))
    dirs /= np.linalg.norm(dirs, axis=1)[:, None]
    p = dirs * (75.0 + rng.uniform(-10, 10, len(dirs)))[:, None]
    q.distance(p[:10])  # compile or load the kernels
    best = float("inf")
    for _ in range(max(1, a.repeat)):
        t = time.perf_counter()
        d = q.distance(p)
        best = min(best, time.perf_counter() - t)
    err = float(np.abs(d - np.abs(np.linalg.norm(p, axis=1) - 75.0)).max())
    print(f"MeshQuery.distance: {len(p)} points, {len(m.faces)} triangles: best {best:.3f} s "
          f"of {a.repeat}, largest error against the sphere {err:.4f} mm")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
