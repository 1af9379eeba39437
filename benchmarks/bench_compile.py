"""Kernel compile times with a cold cache: each kernel in one process, sorted, then all of them in parallel.

    python benchmarks/bench_compile.py                 # measure; prints the table, writes compile_results.json
    python benchmarks/bench_compile.py --record FILE   # first merge FILE (the tests' signatures) into the list

FILE comes from a test run with ``SDFJOINT_RECORD_KERNELS=FILE`` (tests/conftest.py): every
signature the tests compiled. The list, with the times measured here, is
``src/sdfjoint/kernel_signatures.pkl``: ``sdfjoint kernels --compile`` (scripts/setup) compiles
from it, and a carve estimates its "compiling kernels once (about N s)" from the times.
Each measurement uses a fresh NUMBA_CACHE_DIR, so nothing cached before counts.
"""

from __future__ import annotations

import argparse
import json
import os
import pickle
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = Path(__file__).with_name("compile_results.json")


def _serial(cache: str) -> dict:
    """Every recorded signature compiled one after another in one fresh process: {module: {fn: [(sig, s)]}}."""
    code = ("import pickle, sys; from sdfjoint import kernels\n"
            "sigs = kernels.load_signatures(); out = {}\n"
            "for wave in kernels._waves(sigs):\n"
            "    for m in wave:\n"
            "        out[m] = kernels._compile_module(m, sigs[m])[3]\n"
            "sys.stdout.buffer.write(pickle.dumps(out))\n")
    env = dict(os.environ, NUMBA_CACHE_DIR=cache)
    res = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, check=True)
    return pickle.loads(res.stdout)


def _parallel(cache: str, jobs: int) -> float:
    env = dict(os.environ, NUMBA_CACHE_DIR=cache)
    t = time.perf_counter()
    subprocess.run([sys.executable, "-m", "sdfjoint", "kernels", "--compile", "--jobs", str(jobs)], env=env, check=True,
                   capture_output=True)
    return time.perf_counter() - t


def _startup(cache: str) -> float:
    """Import sdfjoint and check the cache (what a warm run does before its work)."""
    env = dict(os.environ, NUMBA_CACHE_DIR=cache)
    code = "import time; t=time.perf_counter(); from sdfjoint import kernels; m=kernels.missing(); print(time.perf_counter()-t, m.kernels)"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, check=True, text=True)
    secs, missing = out.stdout.split()
    assert int(missing) == 0, f"{missing} kernels still missing from a filled cache"
    return float(secs)


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--record", default=None, help="signatures recorded by a test run to merge in first")
    p.add_argument("--jobs", type=int, default=os.cpu_count())
    args = p.parse_args()
    sys.path.insert(0, str(ROOT / "src"))
    from sdfjoint import kernels

    if args.record:
        with open(args.record, "rb") as f:
            seen = pickle.load(f)
        have = kernels.load_signatures()
        for mod, fns in seen.items():
            for fn, sigs in fns.items():
                known = {s for s, _ in have.setdefault(mod, {}).setdefault(fn, [])}
                have[mod][fn].extend((s, t) for s, t in sigs if s not in known)
        kernels.save_signatures(have)
    with tempfile.TemporaryDirectory() as cache:
        t0 = time.perf_counter()
        times = _serial(cache)
        serial = time.perf_counter() - t0
        startup = _startup(cache)
    # the measured times go back into the list: they are what a carve's estimate adds up
    sigs = kernels.load_signatures()
    for mod, fns in times.items():
        for fn, entries in fns.items():
            measured = {s: t for s, t in entries}
            sigs[mod][fn] = [(s, measured.get(s, t)) for s, t in sigs[mod][fn]]
    kernels.save_signatures(sigs)
    with tempfile.TemporaryDirectory() as cache:
        par = _parallel(cache, args.jobs)
    rows = sorted(((t, f"{m}.{fn}") for m, fns in times.items() for fn, e in fns.items() for _, t in e),
                  reverse=True)
    print(f"{'seconds':>8}  kernel (first compile, its callees included)")
    for t, name in rows:
        print(f"{t:8.2f}  {name}")
    total = sum(t for t, _ in rows)
    print(f"{len(rows)} signatures of {sum(len(f) for f in times.values())} kernels in {len(times)} modules: "
          f"{total:.1f} s compiling, {serial:.1f} s in one process; {par:.1f} s with {args.jobs} processes "
          f"(sdfjoint kernels --compile); warm start (import and cache check) {startup:.2f} s")
    OUT.write_text(json.dumps({"signatures": len(rows), "modules": len(times), "compile_s": round(total, 2),
                               "serial_s": round(serial, 2), "parallel_s": round(par, 2), "jobs": args.jobs,
                               "warm_start_s": round(startup, 3),
                               "slowest": [{"kernel": n, "s": round(t, 2)} for t, n in rows[:25]]}, indent=2))


if __name__ == "__main__":
    main()
