"""Benchmark: the whole carve on the shared models against OpenVDB's floor.

For each model and voxel size, in a fresh subprocess (so peak memory is per run):

* ``sdfjoint``: seconds per stage of ``run_carve`` and the process's peak RSS (the
  libraries are imported before the clock starts, as the floor's pyopenvdb is, and
  numba is started (its first call anywhere loads its typing and target registries,
  some 0.2 s once per process); both are reported apart as ``imports_s``; loading
  our cached kernels at their first call is timed);
* the simplification of the print (``simplify``, a stage of its own that the
  floor has no counterpart of) is reported apart: the ratio compares the carve
  without it (``total_meshed``) with the floor, and ``simplify / mesh`` says
  how it compares with marching cubes;
* the floor: pyopenvdb ``createLevelSetFromPolygons`` (3-voxel half width) plus
  ``convertToPolygons`` on the same mesh (after loading and welding) at the
  same voxel size.

Usage::

    .venv/bin/python benchmarks/bench_carve.py [--models DIR] [--voxels 0.25 0.1] [--height 150]

Prints a table and writes ``benchmarks/results.json``.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
DEFAULT_MODELS = HERE.parent.parent / "shared" / "models"


def clearance_for(voxel: float) -> float:
    """The paper's d = 0.3 mm where the voxel resolves it (voxel <= d/2), else 2.4 voxels."""
    return 0.3 if voxel <= 0.15 else round(2.4 * voxel, 3)


#: every module run_carve imports on its way (timed apart, as the floor's import of pyopenvdb is)
STAGE_MODULES = ("sdfjoint.io.load", "sdfjoint.rig.segment", "sdfjoint.solid.fabrication", "sdfjoint.solid.floating",
                 "sdfjoint.grid.labels", "sdfjoint.solid.scale_axis", "sdfjoint.rig.locate", "sdfjoint.joints.ball",
                 "sdfjoint.joints.hinge", "sdfjoint.carving.hulls", "sdfjoint.carving.collisions", "sdfjoint.checks.motion",
                 "sdfjoint.checks.audit", "sdfjoint.mesh.extract", "sdfjoint.checks.parts", "sdfjoint.mesh.query")


def _start_numba() -> None:
    """Numba's one-time start-up: the first jitted call of a process loads numba's
    typing and target registries (an import-like cost paid once, whatever runs)."""
    import numba

    @numba.njit
    def _one(x):
        return x + 1

    _one(1)


def _peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def one(model: str, voxel: float, height: float, what: str) -> dict:
    from sdfjoint.io.load import load_skinned

    if what == "floor":
        from sdfjoint.grid.sparse import import_openvdb

        vdb = import_openvdb("the benchmark floor")
        import numpy as np

        mesh = load_skinned(model, height=height)
        t = time.perf_counter()
        xf = vdb.createLinearTransform(voxelSize=voxel)
        g = vdb.FloatGrid.createLevelSetFromPolygons(
            np.ascontiguousarray(mesh.vertices, dtype=np.float32),
            triangles=np.ascontiguousarray(mesh.faces, dtype=np.uint32),
            transform=xf, halfWidth=3.0)
        t_ls = time.perf_counter() - t
        t = time.perf_counter()
        pts, tris, quads = g.convertToPolygons()
        t_mesh = time.perf_counter() - t
        return {"what": what, "seconds": {"level set": t_ls, "polygons": t_mesh,
                                          "total": t_ls + t_mesh},
                "active_voxels": int(g.activeVoxelCount()), "peak_mb": _peak_mb()}
    t = time.perf_counter()
    import importlib

    from sdfjoint.pipeline import CarveSettings, PrinterSettings, run_carve

    # the libraries the stages import lazily (numpy, scipy, numba, ...), imported
    # before the clock starts as the floor's pyopenvdb is; numba's loading of its
    # cached kernels happens at their first call and is timed
    for mod in STAGE_MODULES:
        importlib.import_module(mod)
    _start_numba()
    t_import = time.perf_counter() - t
    t = time.perf_counter()
    res = run_carve(model, CarveSettings(height=height, voxel=voxel,
                                         printer=PrinterSettings(clearance=clearance_for(voxel))))
    total = time.perf_counter() - t
    sec = dict(res.report["seconds"])
    sec["total"] = total
    sec["total_meshed"] = total - sec.get("simplify", 0.0)
    sp = res.report.get("simplify", {})
    return {"what": what, "seconds": sec, "imports_s": round(t_import, 3), "peak_mb": _peak_mb(),
            "triangles": sp.get("triangles_after"), "triangles_raw": sp.get("triangles_before"),
            "simplify_over_mesh": (round(sec["simplify"] / sec["mesh"], 2) if sec.get("mesh") else None),
            "bricks": res.report["grid"]["bricks_carved"], "parts": res.report["output"]["parts"],
            "joints": res.report["output"]["accepted_joints"], "clearance": clearance_for(voxel),
            "checks_ok": bool(res.report["output"]["parts_match"] and res.report["output"]["gap_ok"]
                              and res.report["output"]["all_watertight"])}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--models", default=str(DEFAULT_MODELS))
    ap.add_argument("--voxels", type=float, nargs="+", default=[0.25, 0.1])
    ap.add_argument("--height", type=float, default=150.0)
    ap.add_argument("--one", nargs=3, metavar=("MODEL", "VOXEL", "WHAT"), help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.one:
        print(json.dumps(one(a.one[0], float(a.one[1]), a.height, a.one[2])))
        return 0
    models = sorted(Path(a.models).glob("*.glb"))
    if not models:
        print(f"no .glb models in {a.models}", file=sys.stderr)
        return 2
    # compile numba's kernels (cached on disk) before anything is timed: every
    # model once at a coarse voxel, so that each model's own code paths (open
    # meshes' classification, floating pieces, joints) are compiled too
    warm = [HERE.parent / "examples" / "chain3.glb"] + models
    for w in warm:
        subprocess.run([sys.executable, __file__, "--height", "45" if w.parent == HERE.parent / "examples"
                        else str(a.height), "--one", str(w), "0.5" if w in models else "0.3", "sdfjoint"],
                       capture_output=True, text=True)
    rows = []
    for m in models:
        for v in a.voxels:
            row = {"model": m.name, "voxel": v}
            for what in ("floor", "sdfjoint"):
                p = subprocess.run([sys.executable, __file__, "--height", str(a.height), "--one",
                                    str(m), str(v), what], capture_output=True, text=True)
                if p.returncode != 0:
                    row[what] = {"error": p.stderr.strip().splitlines()[-1:]}
                    continue
                row[what] = json.loads(p.stdout.strip().splitlines()[-1])
            rows.append(row)
            f, s = row.get("floor", {}), row.get("sdfjoint", {})
            if "seconds" in f and "seconds" in s:
                ratio = s["seconds"]["total_meshed"] / f["seconds"]["total"]
                stages = ", ".join(f"{k} {x:.2f}" for k, x in s["seconds"].items()
                                   if k not in ("total", "total_meshed"))
                print(f"{m.name:22s} voxel {v:5.3f} mm, d {s['clearance']:g} mm: sdfjoint "
                      f"{s['seconds']['total_meshed']:7.2f} s without simplify, simplify "
                      f"{s['seconds'].get('simplify', 0):.2f} s = {s['simplify_over_mesh']}x mesh, "
                      f"{s['triangles_raw']} -> {s['triangles']} triangles "
                      f"(peak {s['peak_mb']:.0f} MB, {s['joints']} joints, "
                      f"{s['parts']} parts, checks {'ok' if s['checks_ok'] else 'FAILED'}) | "
                      f"floor {f['seconds']['total']:6.2f} s (peak {f['peak_mb']:.0f} MB) | "
                      f"ratio {ratio:.2f}\n    stages: {stages}", flush=True)
            else:
                print(f"{m.name} voxel {v}: {row}", flush=True)
    (HERE / "results.json").write_text(json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
