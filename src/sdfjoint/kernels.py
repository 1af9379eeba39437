"""The compiled kernels: where numba keeps them, compiling all of them ahead of a run, and compile time.

Every stage's numba kernels are compiled on their first call and kept in
numba's on-disk cache, so a run compiles only what changed since the last one.

* **Where the cache lives.** In ``$XDG_CACHE_HOME/sdfjoint/numba/VERSION-HASH``
  (``~/.cache/sdfjoint/...``), set through ``NUMBA_CACHE_DIR`` when
  :mod:`sdfjoint` is imported, before any stage imports numba
  (:func:`configure_cache`); HASH is that of every kernel module's source.
  numba keys a cached kernel on its own file only, so a kernel that inlines a
  helper from another file would keep a stale copy when only the helper
  changed; one folder per state of all the sources cannot. It also works from
  a read-only install (a wheel in site-packages, a read-only checkout). The
  three newest folders are kept. A ``NUMBA_CACHE_DIR`` the user set wins.
* **Compiling ahead.** :data:`SIGNATURES` lists every kernel with the argument
  types a run calls it with (recorded by ``benchmarks/bench_compile.py
  --record``). :func:`compile_all` compiles them from that list in a few
  processes, a module once the kernel modules it imports are done (so no two
  processes write one cache file), the one holding the most work back first;
  ``scripts/setup`` runs it (``sdfjoint kernels --compile``, which also shows
  where the cache is and ``--clear`` empties it).
* **Saying so.** :func:`missing` lists the kernels whose cache is absent or
  stale and estimates how long compiling them takes, so that a run can say
  "compiling kernels once (about N s)" before it starts; :class:`CompileClock`
  measures the compile time inside a stage, which the stage timings leave out.
"""

from __future__ import annotations

import importlib
import os
import pickle
import re
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

#: every kernel's signatures and cold compile time: {module: {function: [(argtypes, seconds), ...]}}
SIGNATURES = Path(__file__).with_name("kernel_signatures.pkl")
_PKG = Path(__file__).resolve().parent


#: cache folders of other source states kept beside the current one
KEEP = 3


def user_cache_dir() -> Path:
    """The folder holding one cache folder per state of the kernels' sources."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "sdfjoint" / "numba"


def source_hash() -> str:
    """A hash of every kernel module's source (12 hex digits)."""
    import hashlib

    h = hashlib.sha256()
    for path in sorted(_PKG.rglob("*.py")):
        text = path.read_bytes()
        if _KERNEL_DECORATOR.search(text):
            h.update(str(path.relative_to(_PKG)).encode() + b"\0" + text)
    return h.hexdigest()[:12]


#: a line that decorates a function with numba's njit: what makes a module a kernel module
_KERNEL_DECORATOR = re.compile(rb"^[ \t]*@[\w.]*njit\(", re.M)


def _chosen() -> bool:
    return os.environ.get("SDFJOINT_NUMBA_CACHE") == os.environ.get("NUMBA_CACHE_DIR")


def configure_cache() -> None:
    """Point numba's cache at this source state's folder (module docstring), unless the user chose one."""
    if os.environ.get("NUMBA_CACHE_DIR") and not _chosen():
        return
    from . import __version__

    folder = user_cache_dir() / f"{__version__}-{source_hash()}"
    os.environ["NUMBA_CACHE_DIR"] = os.environ["SDFJOINT_NUMBA_CACHE"] = str(folder)
    if "numba" in sys.modules:  # imported before sdfjoint: tell its config too
        sys.modules["numba"].config.CACHE_DIR = str(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        others = sorted((p for p in folder.parent.iterdir() if p.is_dir() and p != folder),
                        key=lambda p: p.stat().st_mtime, reverse=True)
        for old in others[KEEP:]:
            import shutil

            shutil.rmtree(old, ignore_errors=True)
    except OSError:  # numba says so itself if it cannot write there
        pass


def cache_location() -> str:
    """Where this installation's kernels are cached (for the CLI and the README)."""
    return os.environ.get("NUMBA_CACHE_DIR", "numba's default")


def clear_cache() -> int:
    """Delete every cached kernel of this package; returns how many files went.

    Ours (:func:`user_cache_dir`, every source state) go whole; in a
    ``NUMBA_CACHE_DIR`` the user chose, only the files numba keeps for sdfjoint.
    """
    import shutil

    n = 0
    if _chosen() or not os.environ.get("NUMBA_CACHE_DIR"):
        root = user_cache_dir()
        if root.is_dir():
            n = sum(1 for f in root.rglob("*") if f.suffix in (".nbi", ".nbc"))
            shutil.rmtree(root, ignore_errors=True)
        return n
    root = Path(os.environ["NUMBA_CACHE_DIR"])
    for f in root.rglob("*"):
        if f.suffix in (".nbi", ".nbc") and "sdfjoint" in f.relative_to(root).parts:
            f.unlink()
            n += 1
    return n


def kernel_modules() -> list[str]:
    """The package's modules that define numba kernels (by their source, without importing them)."""
    out = []
    for path in sorted(_PKG.rglob("*.py")):
        if _KERNEL_DECORATOR.search(path.read_bytes()):
            rel = path.relative_to(_PKG.parent).with_suffix("")
            out.append(".".join(rel.parts))
    return out


def dispatchers(module) -> dict:
    """The numba dispatchers a module defines, by name."""
    from numba.core.registry import CPUDispatcher

    return {k: v for k, v in vars(module).items()
            if isinstance(v, CPUDispatcher) and v.py_func.__module__ == module.__name__}


def record() -> dict:
    """The signatures every kernel has been compiled for in this process (after a run)."""
    out = {}
    for name in kernel_modules():
        mod = sys.modules.get(name)
        if mod is None:
            continue
        sigs = {fn: [(tuple(s), 0.0) for s in d.signatures] for fn, d in dispatchers(mod).items() if d.signatures}
        if sigs:
            out[name] = sigs
    return out


def load_signatures() -> dict:
    """:data:`SIGNATURES` (empty when absent or written by another numba)."""
    try:
        with open(SIGNATURES, "rb") as f:
            data = pickle.load(f)
    except Exception:  # no file, or types this numba cannot read: compile on first use
        return {}
    import numba

    return data["kernels"] if data.get("numba") == numba.__version__ else {}


def save_signatures(kernels: dict, path: Path = SIGNATURES) -> None:
    import numba

    with open(path, "wb") as f:
        pickle.dump({"numba": numba.__version__, "kernels": kernels}, f)


def _cached(d, sig) -> bool:
    """Whether the dispatcher's cache holds a fresh compile of ``sig``."""
    try:
        index = d._cache._cache_file._load_index()
        return d._cache._index_key(sig, d.targetctx.codegen()) in index
    except Exception:  # a cache numba cannot read counts as missing
        return False


@dataclass
class Missing:
    """Kernels a run would compile: how many of how many, and about how long that takes (s)."""

    kernels: int
    total: int
    seconds: float


def missing(modules: list[str] | None = None) -> Missing:
    """The recorded kernels whose cache is absent or stale (imports their modules, compiles nothing)."""
    sigs = load_signatures()
    n = total = 0
    secs = 0.0
    for name, fns in sigs.items():
        if modules is not None and name not in modules:
            continue
        try:
            mod = importlib.import_module(name)
        except ImportError:
            continue
        ds = dispatchers(mod)
        for fn, entries in fns.items():
            for sig, t in entries:
                total += 1
                if fn in ds and not _cached(ds[fn], sig):
                    n += 1
                    secs += t
    return Missing(n, total, secs)


def _deps(sigs: dict) -> dict[str, set[str]]:
    """Each kernel module's kernel modules that it imports (read from its source)."""
    import ast

    names = set(sigs)
    deps = {}
    for name in names:
        path = _PKG.parent.joinpath(*name.split(".")).with_suffix(".py")
        here = name.split(".")[:-1]
        found = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom):
                base = here[:len(here) - node.level + 1] if node.level else []
                mod = ".".join(base + ([node.module] if node.module else []))
                for a in node.names:
                    for cand in (f"{mod}.{a.name}", mod):
                        if cand in names and cand != name:
                            found.add(cand)
        deps[name] = found
    return deps


def _waves(sigs: dict) -> list[list[str]]:
    """Kernel modules in waves: each module after every kernel module it imports."""
    deps = _deps(sigs)
    names = set(deps)
    waves, done = [], set()
    while len(done) < len(names):
        wave = sorted(n for n in names - done if deps[n] <= done)
        if not wave:  # a cycle (test_structure forbids them): finish in one wave
            wave = sorted(names - done)
        waves.append(wave)
        done |= set(wave)
    return waves


def _priorities(sigs: dict, deps: dict) -> dict[str, float]:
    """Each module's recorded compile seconds plus the longest chain of modules waiting on it
    (list scheduling's bottom level: the module that holds the most work back goes first)."""
    level: dict[str, float] = {}
    for wave in reversed(_waves(sigs)):  # every module after the ones that import it
        for m in wave:
            cost = sum(t for entries in sigs[m].values() for _, t in entries)
            level[m] = cost + max((level.get(u, 0.0) for u in deps if m in deps[u]), default=0.0)
    return level


def _compile_module(name: str, entries: dict) -> tuple[str, int, float, dict]:
    """Compile one module's recorded signatures (in a worker process); their times by function."""
    t0 = time.perf_counter()
    mod = importlib.import_module(name)
    ds = dispatchers(mod)
    n = 0
    times = {}
    for fn, sigs in entries.items():
        d = ds.get(fn)
        if d is None:
            continue
        for sig, _ in sigs:
            t = time.perf_counter()
            try:
                d.compile(sig)
            except Exception:  # a signature the code no longer takes: compiled on first use instead
                continue
            times.setdefault(fn, []).append((sig, time.perf_counter() - t))
            n += 1
    return name, n, time.perf_counter() - t0, times


def compile_all(jobs: int | None = None, progress=None) -> tuple[int, float, dict]:
    """Compile every recorded kernel into the cache with ``jobs`` processes (default: all cores).

    A module starts once every kernel module it imports is done (so no two
    processes write one cache file), and of the modules ready, the one that
    holds the most work back starts first (:func:`_priorities`), so a core
    idles only when nothing is ready. Returns how many signatures were
    compiled or found cached, the seconds it took, and each one's time in
    its process (a cache hit takes ~0 s).
    """
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, wait

    sigs = load_signatures()
    jobs = max(1, jobs or os.cpu_count() or 1)
    deps = _deps(sigs)
    level = _priorities(sigs, deps)
    t0 = time.perf_counter()
    n = 0
    times = {}
    pending, done, running = set(sigs), set(), {}
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=jobs, mp_context=ctx) as pool:
        while pending or running:
            ready = sorted((m for m in pending if deps[m] <= done), key=lambda m: (-level[m], m))
            if not ready and not running:  # a cycle (test_structure forbids them): start the rest
                ready = sorted(pending)
            for m in ready[:jobs - len(running)]:
                pending.discard(m)
                running[pool.submit(_compile_module, m, sigs[m])] = m
            finished, _ = wait(list(running), return_when=FIRST_COMPLETED)
            for fut in finished:
                done.add(running.pop(fut))
                name, k, _, t = fut.result()
                n += k
                times[name] = t
                if progress:
                    progress(len(done), len(sigs), time.perf_counter() - t0)
    return n, time.perf_counter() - t0, times


class CompileClock:
    """Seconds numba spent compiling inside ``with clock.measure():`` blocks (cache loads excluded)."""

    def __init__(self):
        self.seconds = 0.0

    @contextmanager
    def measure(self):
        from numba.core import event

        spent = []
        with event.install_timer("numba:compile", spent.append):
            yield spent
        if spent:
            self.seconds += spent[0]


