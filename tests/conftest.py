"""Shared test fixtures."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

try:  # run from a checkout without an installed package
    import sdfjoint  # noqa: F401
except ImportError:  # pragma: no cover - depends on how the tests are run
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))


@pytest.fixture(scope="session")
def shared_models() -> Path:
    """Folder of real skinned characters (Fox.glb, RobotExpressive.glb) beside the checkout.

    The models are not part of the repository; tests that use them skip when
    the folder is absent.
    """
    folder = Path(__file__).resolve().parents[1].parent / "shared" / "models"
    if not folder.is_dir():
        pytest.skip(f"real models not found at {folder}")
    return folder


@pytest.fixture(scope="session", autouse=True)
def _record_kernel_signatures():
    """With SDFJOINT_RECORD_KERNELS=FILE, add every kernel signature the tests compiled to FILE
    (benchmarks/bench_compile.py --record merges it into sdfjoint/kernel_signatures.pkl)."""
    yield
    path = os.environ.get("SDFJOINT_RECORD_KERNELS")
    if path:
        import pickle

        from sdfjoint import kernels

        seen = kernels.record()
        try:
            with open(path, "rb") as f:
                old = pickle.load(f)
        except FileNotFoundError:
            old = {}
        for mod, fns in seen.items():
            for fn, sigs in fns.items():
                have = old.setdefault(mod, {}).setdefault(fn, [])
                known = {s for s, _ in have}
                have.extend((s, t) for s, t in sigs if s not in known)
        with open(path, "wb") as f:
            pickle.dump(old, f)
