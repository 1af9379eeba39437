"""The kernels' cache: where it lives, what it misses, compiling ahead, and compile time kept apart."""

import os
import subprocess
import sys

import numba as nb

from sdfjoint import kernels


def _run(code: str, **env) -> str:
    full = dict(os.environ, **env)
    full.pop("SDFJOINT_NUMBA_CACHE", None)
    if "NUMBA_CACHE_DIR" not in env:
        full.pop("NUMBA_CACHE_DIR", None)
    return subprocess.run([sys.executable, "-c", code], env=full, capture_output=True, text=True,
                          check=True).stdout.strip()


def test_the_cache_folder_is_per_user_and_per_source_state(tmp_path):
    where = _run("import os, sdfjoint; print(os.environ['NUMBA_CACHE_DIR'])", XDG_CACHE_HOME=str(tmp_path))
    assert where == str(tmp_path / "sdfjoint" / "numba" / f"0.1.0-{kernels.source_hash()}")
    # a folder the user chose wins
    mine = tmp_path / "mine"
    assert _run("import os, sdfjoint; print(os.environ['NUMBA_CACHE_DIR'])",
                XDG_CACHE_HOME=str(tmp_path), NUMBA_CACHE_DIR=str(mine)) == str(mine)


def test_waves_compile_a_modules_kernel_imports_first():
    waves = kernels._waves(kernels.load_signatures())
    at = {m: i for i, w in enumerate(waves) for m in w}
    assert at["sdfjoint.carving._kernels"] > at["sdfjoint.carving._zone_kernels"]
    assert at["sdfjoint.carving._kernels"] > at["sdfjoint.carving._hinge_kernels"]
    assert at["sdfjoint.carving._zone_kernels"] > at["sdfjoint.grid._kernels"]
    assert sorted(at) == sorted(kernels.load_signatures())


def test_a_module_holding_others_back_compiles_first():
    sigs = kernels.load_signatures()
    deps = kernels._deps(sigs)
    level = kernels._priorities(sigs, deps)
    assert sorted(level) == sorted(sigs)
    for mod, imports in deps.items():
        for dep in imports:  # what a module imports holds it back, so it ranks above it
            assert level[dep] > level[mod]
    # only modules that decorate kernels count, not the one that reads their sources
    assert "sdfjoint.kernels" not in kernels.kernel_modules()
    assert set(sigs) <= set(kernels.kernel_modules())


def test_an_empty_cache_misses_a_module_until_it_is_compiled(tmp_path):
    mod = "sdfjoint.grid._kernels"
    probe = f"from sdfjoint import kernels; m = kernels.missing([{mod!r}]); print(m.kernels, m.total, m.seconds)"
    k, total, secs = _run(probe, XDG_CACHE_HOME=str(tmp_path)).split()
    assert int(k) == int(total) > 0 and float(secs) > 0
    _run(f"from sdfjoint import kernels; kernels._compile_module({mod!r}, kernels.load_signatures()[{mod!r}])",
         XDG_CACHE_HOME=str(tmp_path))
    k, total, _ = _run(probe, XDG_CACHE_HOME=str(tmp_path)).split()
    assert int(k) == 0 and int(total) > 0


def test_compile_time_is_measured_apart_and_only_once():
    @nb.njit
    def twice(x):
        return 2 * x

    clock = kernels.CompileClock()
    with clock.measure():
        assert twice(3) == 6
    first = clock.seconds
    with clock.measure():
        assert twice(4) == 8
    assert first > 0 and clock.seconds == first
