"""sdfjoint: fabricate articulated characters from skinned meshes.

The pipeline follows Bächer, Bickel, James & Pfister, "Fabricating Articulated
Characters from Skinned Meshes", SIGGRAPH 2012 (Fig. 3); one subpackage per stage:

``io`` (the skinned mesh) -> ``rig`` (§5.1 rigid links, transitions, joint
locations) -> ``solid`` (§3.1 the fabrication grid, floating pieces, voids;
§5.1 the scale axis) -> ``joints`` (§5.2 joint types, critical areas, max-min
optimisation) -> ``carving`` (§5.3 joint hulls and CSG, §5.4 collisions) ->
``mesh`` (marching cubes, simplification, files) -> ``checks`` (parts, gaps,
range sweep, capture); ``grid`` is the sparse signed distance grid they share,
``tools`` the inspection, tuning and calibration commands.

Units are millimetres everywhere after loading; signed distances are negative
inside. The public API::

    import sdfjoint
    result = sdfjoint.carve("character.glb", voxel=0.15)   # a CarveResult
    result.failed, result.to_json(), result.mesh
    mesh = sdfjoint.load("character.glb", height=150)       # a SkinnedMesh
"""

from __future__ import annotations

__version__ = "0.1.0"

from .kernels import configure_cache as _configure_cache  # noqa: E402

_configure_cache()  # before any stage imports numba: a read-only install caches kernels per user

__all__ = ["carve", "load", "CarveSettings", "PrinterSettings", "CarveResult", "JointReport", "JointCheck",
           "PartCheck", "PrintChecks", "register_joint", "__version__"]


def carve(path, settings=None, *, progress=None, warn=None, keep_grid: bool = False, **overrides):
    """Carve the character at ``path`` (:func:`sdfjoint.pipeline.run_carve`): a :class:`CarveResult`.

    ``settings`` is a :class:`CarveSettings` (default: the defaults), ``overrides``
    its fields by name (``voxel=0.1``, ``height=120``).
    """
    from dataclasses import replace

    from .pipeline import CarveSettings, run_carve

    s = settings if settings is not None else CarveSettings()
    if overrides:
        s = replace(s, **overrides)
    return run_carve(path, s, progress=progress, warn=warn, keep_grid=keep_grid)


def load(path, *, height: float | None = None):
    """The skinned mesh at ``path`` scaled to ``height`` mm (:func:`sdfjoint.io.load.load_skinned`)."""
    from .io.load import load_skinned
    from .tolerances import defaults

    return load_skinned(path, height=defaults.height if height is None else height)


def __getattr__(name: str):
    if name in ("CarveSettings", "PrinterSettings"):
        from . import pipeline

        return getattr(pipeline, name)
    if name in ("CarveResult", "JointReport", "JointCheck", "PartCheck", "PrintChecks"):
        from . import report

        return getattr(report, name)
    if name == "register_joint":
        from .joints.registry import register_joint

        return register_joint
    raise AttributeError(f"module 'sdfjoint' has no attribute {name!r}")
