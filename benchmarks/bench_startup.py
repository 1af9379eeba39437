"""A warm run's start-up apart from its work: the README's carve of the shipped example, kernels cached.

    python benchmarks/bench_startup.py                  # 3 runs; prints the table, writes startup_results.json
    python benchmarks/bench_startup.py --runs 5 --bytecode --json out.json

Each run is a fresh ``sdfjoint carve examples/chain3.glb -o OUT.stl --height 45`` process (the
README's first command) with every kernel already in numba's on-disk cache (a run that finds
kernels missing compiles them first, untimed). Inside the process a clock charges every second
to one of:

* **imports**: loading modules (ours and the libraries'), the outermost import counted;
* **kernel loads**: numba reading a compiled kernel from its cache at the kernel's first call
  (``numba.core.caching.Cache.load_overload``), numba's own set-up on the first one included;
* **work**: the rest of the command (the stages, writing the files and the summary).

The interpreter's start and exit are the process's wall time outside that clock (the exit's
garbage collection over every object left included). A second that is both (a module imported
while a kernel loads) counts once, for the innermost. The figures printed are
each one's minimum over the runs, and the run with the least wall time (with its CPU time, all
threads, and the load average when it ended: the machine may be shared). ``--bytecode`` keeps
compiled bytecode in a temporary folder (``PYTHONPYCACHEPREFIX``), as a normal install does,
where the environment sets ``PYTHONDONTWRITEBYTECODE``.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = Path(__file__).with_name("startup_results.json")
EXAMPLE = "examples/chain3.glb"
HEIGHT = "45"

#: run inside the measured process: the exclusive clock, then the CLI
_PROBE = r"""
import sys, time
T0 = time.perf_counter()
import importlib._bootstrap as _b

spent = {"imports": 0.0, "kernel loads": 0.0}
n_loads = [0]
stack = []  # categories being timed, innermost last
mark = [time.perf_counter()]

def _switch():
    now = time.perf_counter()
    if stack:
        spent[stack[-1]] += now - mark[0]
    mark[0] = now

def _timed(kind, fn):
    def wrapper(*a, **k):
        _switch()
        stack.append(kind)
        try:
            return fn(*a, **k)
        finally:
            _switch()
            stack.pop()
    return wrapper

_b._find_and_load = _timed("imports", _b._find_and_load)
import sdfjoint  # noqa: F401  (first: it points numba's cache at its folder before numba is imported)
import numba.core.caching as _c
_load = _c.Cache.load_overload

def _counted(self, *a, **k):
    n_loads[0] += 1
    return _load(self, *a, **k)

_c.Cache.load_overload = _timed("kernel loads", _counted)
from sdfjoint.cli import main
sys.argv = ["sdfjoint"] + sys.argv[1:]
rc = main()
inside = time.perf_counter() - T0
print("BENCH_STARTUP", inside, spent["imports"], spent["kernel loads"], n_loads[0], rc, file=sys.stderr)
sys.exit(rc)
"""


def _env(bytecode: str | None) -> dict:
    env = dict(os.environ)
    if bytecode:
        env.pop("PYTHONDONTWRITEBYTECODE", None)
        env["PYTHONPYCACHEPREFIX"] = bytecode
    return env


def _carve_args(out: str) -> list[str]:
    return ["carve", EXAMPLE, "-o", out, "--height", HEIGHT]


def _run(out: str, env: dict) -> dict:
    """One measured carve in its own process."""
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    res = subprocess.run([sys.executable, "-c", _PROBE] + _carve_args(out), cwd=ROOT, env=env,
                         capture_output=True, text=True)
    wall = time.perf_counter() - t
    ru2 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (ru2.ru_utime - ru.ru_utime) + (ru2.ru_stime - ru.ru_stime)
    line = [ln for ln in res.stderr.splitlines() if ln.startswith("BENCH_STARTUP")]
    if res.returncode != 0 or not line:
        raise SystemExit(f"carve failed (rc {res.returncode}):\n{res.stderr[-2000:]}")
    inside, imports, loads, n, _ = line[-1].split()[1:]
    inside, imports, loads = float(inside), float(imports), float(loads)
    stages = json.loads(Path(out).with_name(Path(out).stem + ".report.json").read_text())["seconds"]
    return {"wall_s": wall, "cpu_s": cpu, "load": os.getloadavg()[0], "interpreter_s": wall - inside, "imports_s": imports, "kernel_loads_s": loads,
            "kernels_loaded": int(n), "work_s": inside - imports - loads, "stages_total_s": stages.get("total"),
            "simplify_s": stages.get("simplify")}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--runs", type=int, default=3)
    p.add_argument("--bytecode", action="store_true", help="cache bytecode in a temporary folder")
    p.add_argument("--json", default=str(OUT), help="where to write the results")
    args = p.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        env = _env(os.path.join(tmp, "pyc") if args.bytecode else None)
        out = os.path.join(tmp, "chain3.stl")
        # a first run fills the kernel cache (and the bytecode one) if anything is missing: not timed
        subprocess.run([sys.executable, "-m", "sdfjoint"] + _carve_args(out) + ["--quiet"], cwd=ROOT, env=env,
                       check=True, capture_output=True)
        runs = [_run(out, env) for _ in range(args.runs)]
    keys = ["wall_s", "cpu_s", "interpreter_s", "imports_s", "kernel_loads_s", "work_s", "simplify_s"]
    best = {k: min(r[k] for r in runs) for k in keys}
    fastest = min(runs, key=lambda r: r["wall_s"])
    print(f"warm carve of {EXAMPLE} at {HEIGHT} mm, {args.runs} runs, {os.cpu_count()} cores"
          + (", bytecode cached" if args.bytecode else ""))
    print(f"{'':16s} {'min':>7s} {'fastest run':>12s}")
    names = {"wall_s": "wall", "cpu_s": "cpu (all threads)", "interpreter_s": "start and exit", "imports_s": "imports",
             "kernel_loads_s": "kernel loads", "work_s": "work", "simplify_s": "  of it simplify"}
    for k in keys:
        print(f"{names[k]:16s} {best[k]:7.2f} {fastest[k]:12.2f}")
    start = fastest["interpreter_s"] + fastest["imports_s"] + fastest["kernel_loads_s"]
    print(f"start-up and exit (interpreter, imports, {fastest['kernels_loaded']} kernel loads) {start:.2f} s, "
          f"work {fastest['work_s']:.2f} s of the fastest run's {fastest['wall_s']:.2f} s "
          f"(load average {fastest['load']:.1f} when it ended)")
    Path(args.json).write_text(json.dumps({"command": f"sdfjoint carve {EXAMPLE} -o OUT.stl --height {HEIGHT}",
                                           "cores": os.cpu_count(), "bytecode_cached": args.bytecode,
                                           "min": {k: round(v, 3) for k, v in best.items()},
                                           "runs": [{k: (round(v, 3) if isinstance(v, float) else v)
                                                     for k, v in r.items()} for r in runs]}, indent=2))


if __name__ == "__main__":
    main()
