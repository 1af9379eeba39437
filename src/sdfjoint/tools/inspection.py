"""What sdfjoint sees in a character: the ``sdfjoint inspect`` command.

:func:`inspect_character` loads a skinned character (§3.1), segments it into
rigid links (§5.1) and returns a JSON-able summary: what was found in the
file, the link tree with the vertex count of each link, the unit scale, the
pieces left out and why, and every transition with its PCA plane and the
reason it was kept or filtered.  :func:`render_segmentation` draws the
segmentation like Fig. 4 of the paper: triangles coloured by link, the
transitions as discs (green kept, red filtered), front and side views.

The module is named ``inspection`` so that it does not shadow the standard
library's :mod:`inspect`.
"""

from __future__ import annotations

import io
import math
import os
from pathlib import Path

import numpy as np

from ..io.atomic import write_bytes_atomic
from ..tolerances import defaults
from ..rig.segment import DEFAULT_DEGENERACY_FACTOR, Segmentation, Transition, segment
from ..io.skinned import SkinnedMesh

__all__ = ["MAX_DRAWN_FACES", "format_summary", "inspect_character", "inspect_mesh", "render_segmentation",
           "summarize", "write_json"]

#: Most triangles drawn; larger meshes are decimated by vertex clustering
#: (vertices snapped to a grid and merged, collapsed triangles dropped) and the
#: picture says so.
MAX_DRAWN_FACES = 30000

_KEPT_COLOUR = "#1a9641"
_FILTERED_COLOUR = "#d7191c"


# ----------------------------------------------------------------------------
# summary
# ----------------------------------------------------------------------------


def inspect_character(path: str | os.PathLike, *, height: float = defaults.height,
                      degeneracy_factor: float = DEFAULT_DEGENERACY_FACTOR, seed: int = 0) -> dict:
    """Load and segment a skinned character and summarise what was found (§3.1, §5.1).

    Parameters
    ----------
    path : str or path-like
        glTF 2.0 character (see :func:`sdfjoint.io.load.load_skinned`).
    height : float, keyword-only
        Height in mm of the loaded character (default 150).
    degeneracy_factor : float, keyword-only
        f of §5.1 (a transition with λ3 >= f·λ2 is filtered).
    seed : int, keyword-only
        Seed for the link order of ambiguous transitions.

    Returns
    -------
    dict
        JSON-able summary; see :func:`summarize`.

    Raises
    ------
    SdfjointError
        From the loader (bad file) or the segmentation (bad settings).
    """
    _, _, summary = inspect_mesh(path, height=height, degeneracy_factor=degeneracy_factor, seed=seed)
    return summary


def inspect_mesh(path: str | os.PathLike, *, height: float = defaults.height,
                 degeneracy_factor: float = DEFAULT_DEGENERACY_FACTOR,
                 seed: int = 0) -> tuple[SkinnedMesh, Segmentation, dict]:
    """Like :func:`inspect_character` but also return the mesh and its segmentation."""
    from ..io.load import load_skinned

    mesh = load_skinned(path, height=height)
    seg = segment(mesh, degeneracy_factor=degeneracy_factor, seed=seed)
    summary = summarize(mesh, seg)
    summary["settings"] = {"height_mm": float(height), "degeneracy_factor": float(degeneracy_factor),
                           "seed": int(seed)}
    return mesh, seg, summary


#: the heights (mm) ``inspect`` counts the joints a design would build at
HEIGHTS = (100.0, 150.0, 200.0, 250.0, 300.0)


def joints_by_height(mesh: SkinnedMesh, seg: Segmentation, height: float, *, heights=HEIGHTS,
                     printer: str = defaults.printer) -> list[dict]:
    """How many kept transitions get a default joint designed at each height (§5.2, §6; design only).

    r_max is measured once at the kept transitions' centres (the largest
    inscribed sphere of each cross-section) on a coarse fabrication grid of
    the mesh at ``height``; at another height it scales with the figure while
    the printer's d, A_min and r_b stay. Whether a cut there separates the
    links is not part of it (the carve says).
    """
    from ..joints import design_joint
    from ..joints.settings import JointSpec
    from ..mesh.query import MeshQuery
    from ..printers import get_printer
    from ..rig.locate import exposed_faces, locate_joints
    from ..solid.fabrication import build_fabrication_grid

    prof = get_printer(printer)
    rb = prof.bump_radius if prof.bump_radius > prof.clearance else 0.0
    grid = build_fabrication_grid(mesh.vertices, mesh.faces, voxel=height / 400.0).grid
    query = MeshQuery(mesh.vertices, exposed_faces(mesh.vertices, mesh.faces, grid))
    r_max = [loc.r_max for loc in locate_joints(seg, grid, query) if loc.ok]
    spec = JointSpec()
    return [{"height_mm": float(h),
             "joints": sum(design_joint(spec, r * h / height, prof.clearance, a_min=prof.min_area,
                                        bump_radius=rb).feasible for r in r_max)}
            for h in heights]


def _jsonable(value):
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        v = float(value)
        return v if math.isfinite(v) else None
    return value


def _vec(v) -> list[float]:
    return [round(float(x), 4) for x in np.asarray(v, dtype=np.float64).ravel()]


def rms_radius(t: Transition) -> float:
    """RMS distance of a transition's points from its centre (mm): the disc radius drawn."""
    pts = np.asarray(t.points, dtype=np.float64).reshape(-1, 3)
    if len(pts) == 0:
        return 0.0
    return float(np.sqrt(np.mean(np.sum((pts - t.center) ** 2, axis=1))))


def summarize(mesh: SkinnedMesh, seg: Segmentation) -> dict:
    """JSON-able summary of a loaded, segmented character.

    Keys: ``file``, ``found`` (``mesh.info``: meshes, primitives, skins, ...),
    ``pieces`` (primitives kept), ``vertices``, ``triangles``, ``mm_per_unit``,
    ``extent_mm``, ``links`` (index, name, parent, depth, children, vertices),
    ``roots``, ``branching`` (links with more than one child), ``left_out``
    (name, reason), ``transitions`` (parent, child, points, kept, reason, source,
    center, normal, eigenvalues, ratio λ3/λ2 (None when λ2 = 0), rms_radius_mm,
    ambiguous_order), ``counts`` and ``notes``.
    """
    names = list(mesh.link_names)
    parent = np.asarray(mesh.link_parent, dtype=np.int64)
    depth = mesh.link_depth()
    counts = np.asarray(seg.link_vertex_counts, dtype=np.int64)
    children: list[list[int]] = [[] for _ in names]
    for l, p in enumerate(parent):
        if p >= 0:
            children[int(p)].append(l)
    links = []
    for l, name in enumerate(names):
        p = int(parent[l])
        links.append({
            "index": l,
            "name": name,
            "parent": names[p] if p >= 0 else None,
            "parent_index": p,
            "depth": int(depth[l]),
            "children": [names[c] for c in children[l]],
            "vertices": int(counts[l]) if l < len(counts) else 0,
        })
    transitions = []
    for t in seg.transitions:
        ratio = t.ratio
        transitions.append({
            "parent": names[t.parent],
            "child": names[t.child],
            "parent_index": int(t.parent),
            "child_index": int(t.child),
            "points": int(len(t.points)),
            "kept": bool(t.kept),
            "reason": t.reason,
            "source": t.source,
            "center": _vec(t.center),
            "normal": _vec(t.normal),
            "eigenvalues": [float(x) for x in np.asarray(t.eigenvalues, dtype=np.float64)],
            "ratio": round(ratio, 4) if math.isfinite(ratio) else None,
            "rms_radius_mm": round(rms_radius(t), 4),
            "ambiguous_order": bool(t.ambiguous_order),
            "merged_from": [[names[a], names[b]] for a, b in t.merged_from],
        })
    V = np.asarray(mesh.vertices)
    extent = np.ptp(V, axis=0) if len(V) else np.zeros(3)
    kept = sum(t["kept"] for t in transitions)
    summary = {
        "file": str(mesh.source) if mesh.source else "",
        "found": dict(mesh.info),
        "pieces": list(mesh.pieces),
        "vertices": int(len(V)),
        "triangles": int(len(mesh.faces)),
        "mm_per_unit": float(mesh.mm_per_unit),
        "extent_mm": _vec(extent),
        "links": links,
        "roots": [names[l] for l in range(len(names)) if parent[l] < 0],
        "branching": [names[l] for l in range(len(names)) if len(children[l]) > 1],
        "left_out": [{"name": lo.name, "reason": lo.reason} for lo in mesh.left_out],
        "transitions": transitions,
        "counts": {"links": len(names), "transitions": len(transitions), "kept": int(kept),
                   "filtered": len(transitions) - int(kept)},
        "notes": list(seg.notes),
    }
    return _jsonable(summary)


def format_summary(summary: dict) -> str:
    """Readable text of :func:`summarize`'s dict (what ``sdfjoint inspect`` prints)."""
    f = summary.get("found", {})
    lines = [f"sdfjoint inspect {summary.get('file', '')}"]
    lines.append(f"found      {f.get('meshes', '?')} meshes, {f.get('primitives', '?')} primitives used "
                 f"({f.get('skinned_primitives', '?')} skinned, {f.get('rigid_primitives', '?')} rigid under a "
                 f"joint), {f.get('skins', '?')} skins, up to {f.get('influences', '?')} influences per vertex")
    if summary.get("pieces"):
        lines.append(f"pieces     {', '.join(summary['pieces'])}")
    ext = summary.get("extent_mm", [0, 0, 0])
    lines.append(f"mesh       {summary['vertices']} vertices (welded from {f.get('vertices_before_weld', '?')}), "
                 f"{summary['triangles']} triangles, {ext[0]:.1f} x {ext[1]:.1f} x {ext[2]:.1f} mm")
    lines.append(f"scale      {summary['mm_per_unit']:.6g} mm per file unit")
    left = summary.get("left_out", [])
    lines.append(f"left out   {len(left)}" + ("" if left else " (nothing)"))
    for lo in left:
        lines.append(f"  {lo['name']}: {lo['reason']}")
    links = summary["links"]
    lines.append(f"links      {len(links)} (vertices of max weight in brackets)")
    by_name = {l["index"]: l for l in links}
    kids: dict[int, list[int]] = {l["index"]: [] for l in links}
    for l in links:
        if l["parent_index"] >= 0:
            kids[l["parent_index"]].append(l["index"])

    def walk(i: int, indent: int, seen: set) -> None:
        if i in seen:  # defensive: the loader rejects cycles
            return
        seen.add(i)
        l = by_name[i]
        lines.append(f"  {'  ' * indent}{l['name']} [{l['vertices']}]")
        for c in kids[i]:
            walk(c, indent + 1, seen)

    seen: set = set()
    for l in links:
        if l["parent_index"] < 0:
            walk(l["index"], 0, seen)
    c = summary["counts"]
    lines.append(f"transitions {c['transitions']} found, {c['kept']} kept, {c['filtered']} filtered")
    for t in summary["transitions"]:
        ratio = "inf" if t["ratio"] is None else f"{t['ratio']:.2f}"
        cen = ", ".join(f"{x:.1f}" for x in t["center"])
        state = "kept    " if t["kept"] else "filtered"
        line = (f"  {state} {t['parent']} -> {t['child']}: {t['points']} points ({t['source']}), "
                f"centre ({cen}), λ3/λ2 {ratio}")
        if t.get("merged_from"):
            line += ", merged from " + ", ".join(f"{a}/{b}" for a, b in t["merged_from"])
        if not t["kept"]:
            line += f": {t['reason']}"
        lines.append(line)
    if summary.get("rig_preset"):
        lines.append(f"rig        {summary['rig_preset']} (carve --rig auto)")
    hs = summary.get("joints_by_height")
    if hs:
        lines.append("heights    " + ", ".join(f"{h['height_mm']:.0f} mm → {h['joints']}" for h in hs)
                     + f" of {c['kept']} joints designed (the printer's d, A_min; the carve decides the cuts)")
    for n in summary.get("notes", []):
        lines.append(f"note       {n}")
    return "\n".join(lines)


# ----------------------------------------------------------------------------
# picture
# ----------------------------------------------------------------------------


def _link_colours(n: int) -> np.ndarray:
    """n distinct RGB colours (tab20, tab20b, tab20c, then evenly spaced hues)."""
    from matplotlib import colormaps
    from matplotlib.colors import hsv_to_rgb

    from matplotlib.colors import rgb_to_hsv

    base = []
    for name in ("tab20", "tab20b", "tab20c"):
        cmap = colormaps[name]
        # even indices first (the strong colours), then the light ones
        order = list(range(0, 20, 2)) + list(range(1, 20, 2))
        base.extend(cmap(i)[:3] for i in order)
    base = np.array(base)
    # leave out the greens and reds of the kept / filtered transition discs
    h, s, _ = rgb_to_hsv(base).T
    clash = ((h > 0.22) & (h < 0.45) & (s > 0.25)) | (((h < 0.03) | (h > 0.95)) & (s > 0.45))
    base = base[~clash]
    if n <= len(base):
        return base[:n]
    extra = n - len(base)
    hues = (np.arange(extra) * 0.618033988749895) % 1.0
    more = hsv_to_rgb(np.stack([hues, np.full(extra, 0.65), np.full(extra, 0.9)], axis=1))
    return np.concatenate([base, more])


def _cluster_decimate(V: np.ndarray, F: np.ndarray, max_faces: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Vertex-clustering simplification to at most `max_faces` triangles.

    Returns new vertices, new faces, and for each new face the index of the
    original face it came from (its colour).
    """
    tri = V[F]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1).sum()
    lo = V.min(axis=0)
    cell = max(math.sqrt(2.0 * max(area, 1e-12) / max(max_faces, 1)), 1e-9)
    for _ in range(60):
        key = np.floor((V - lo) / cell).astype(np.int64)
        _, inv = np.unique(key, axis=0, return_inverse=True)
        inv = inv.ravel()
        G = inv[F]
        ok = (G[:, 0] != G[:, 1]) & (G[:, 1] != G[:, 2]) & (G[:, 2] != G[:, 0])
        idx = np.flatnonzero(ok)
        _, first = np.unique(np.sort(G[idx], axis=1), axis=0, return_index=True)
        idx = idx[np.sort(first)]
        if len(idx) <= max_faces:
            break
        cell *= 1.2
    n = int(inv.max()) + 1
    newV = np.zeros((n, 3))
    np.add.at(newV, inv, V)
    newV /= np.bincount(inv, minlength=n)[:, None]
    return newV, G[idx], idx


def _disc(center: np.ndarray, normal: np.ndarray, radius: float, n: int = 48) -> np.ndarray:
    normal = np.asarray(normal, dtype=np.float64)
    nn = np.linalg.norm(normal)
    normal = normal / nn if nn > 0 else np.array([0.0, 0.0, 1.0])
    a = np.array([1.0, 0.0, 0.0]) if abs(normal[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(normal, a)
    u /= np.linalg.norm(u)
    v = np.cross(normal, u)
    ang = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    return center + radius * (np.cos(ang)[:, None] * u + np.sin(ang)[:, None] * v)


def render_segmentation(mesh: SkinnedMesh, seg: Segmentation, path_png: str | os.PathLike, *,
                        size: tuple[int, int] = (1200, 900), max_faces: int = MAX_DRAWN_FACES) -> Path:
    """Write a PNG of the segmentation like Fig. 4 of the paper.

    Triangles are coloured one colour per link of maximal weight (triangles
    whose vertices belong to different links are black), transitions are drawn
    as discs in their PCA plane with radius the RMS distance of their points
    from the centre (kept green, filtered red); front view (from -Y, the way a
    glTF character faces) and side view (from +X) side by side, orthographic,
    seen from 10° above so that the discs show as ellipses.

    Meshes of more than `max_faces` triangles are decimated for drawing by
    vertex clustering (at most `max_faces` triangles, each keeping the colour
    of a triangle it came from) and the picture's title says so; each view
    draws only the triangles that face its camera.  The file is written atomically
    (temporary file in the same folder, then :func:`os.replace`).

    Returns the path written.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    path_png = Path(path_png)
    width, height = (int(size[0]), int(size[1]))
    dpi = 100
    fig = Figure(figsize=(width / dpi, height / dpi), dpi=dpi)
    FigureCanvasAgg(fig)

    V = np.asarray(mesh.vertices, dtype=np.float64)
    F = np.asarray(mesh.faces, dtype=np.int64)
    labels = np.asarray(seg.labels, dtype=np.int64)
    colours = _link_colours(max(mesh.n_links, 1))
    fl = labels[F] if len(F) else np.zeros((0, 3), dtype=np.int64)
    mixed = (fl[:, 0] != fl[:, 1]) | (fl[:, 1] != fl[:, 2])
    face_rgb = colours[fl[:, 0]] if len(F) else np.zeros((0, 3))
    face_rgb[mixed] = 0.0
    decimated = False
    if len(F) > max_faces:
        Vd, F, keep = _cluster_decimate(V, F, max_faces)
        face_rgb = face_rgb[keep]
        decimated = True
    else:
        Vd = V
    tri = Vd[F]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    nlen = np.linalg.norm(n, axis=1)
    n = n / np.where(nlen > 0, nlen, 1.0)[:, None]

    lo, hi = (V.min(axis=0), V.max(axis=0)) if len(V) else (np.zeros(3), np.ones(3))
    mid = 0.5 * (lo + hi)
    span = hi - lo
    # (title, elev, azim, direction towards the camera)
    views = (("front (from -Y)", 10.0, -90.0, (0, 2)), ("side (from +X)", 10.0, 0.0, (1, 2)))
    for k, (title, elev, azim, seen_axes) in enumerate(views):
        e, a = math.radians(elev), math.radians(azim)
        to_cam = np.array([math.cos(e) * math.cos(a), math.cos(e) * math.sin(a), math.sin(e)])
        ax = fig.add_subplot(1, 2, k + 1, projection="3d", computed_zorder=False)
        ax.set_proj_type("ortho")
        ax.view_init(elev=elev, azim=azim)
        facing = n @ to_cam
        sel = np.flatnonzero(facing > -1e-6)  # closed surfaces: back faces are hidden anyway
        # Lambert shading towards the camera (plus ambient) so the shape reads.
        light = to_cam + np.array([0.0, 0.0, 0.6])
        light /= np.linalg.norm(light)
        shade = 0.45 + 0.55 * np.clip(np.abs(n[sel] @ light), 0.0, 1.0)
        rgb = np.clip(face_rgb[sel] * shade[:, None], 0.0, 1.0)
        # painter's order, far to near (sorted here once; matplotlib re-sorts within the collection)
        order = np.argsort(tri[sel].mean(axis=1) @ to_cam)
        # edges in the face colour close the anti-aliasing seams between triangles
        pc = Poly3DCollection(tri[sel][order], facecolors=rgb[order], edgecolors=rgb[order], linewidths=0.3)
        pc.set_zorder(1)
        ax.add_collection3d(pc)
        for t in seg.transitions:
            r = rms_radius(t)
            if r <= 0:
                continue
            ring = _disc(np.asarray(t.center, float), np.asarray(t.normal, float), r)
            col = _KEPT_COLOUR if t.kept else _FILTERED_COLOUR
            dc = Poly3DCollection([ring], facecolors=col, edgecolors=col, linewidths=1.5, alpha=0.45)
            dc.set_zorder(2)
            ax.add_collection3d(dc)
            c = np.asarray(t.center, float)
            ax.plot([c[0]], [c[1]], [c[2]], marker="o", markersize=3, color=col, zorder=3)
        # a cube just around what this view shows (the depth axis does not matter)
        half = 0.5 * float(max(span[seen_axes[0]], span[seen_axes[1]])) * 1.04 or 1.0
        ax.set_xlim(mid[0] - half, mid[0] + half)
        ax.set_ylim(mid[1] - half, mid[1] + half)
        ax.set_zlim(mid[2] - half, mid[2] + half)
        ax.set_box_aspect((1, 1, 1), zoom=1.35)
        ax.set_axis_off()
        ax.set_title(title)
    name = Path(mesh.source).name if mesh.source else path_png.name
    kept, filtered = len(seg.kept), len(seg.filtered)
    head = f"{name}: {mesh.n_links} links, {len(mesh.faces)} triangles, {kept} transitions kept, {filtered} filtered"
    if decimated:
        head += f"\n(decimated for drawing by vertex clustering: {len(F)} of {len(mesh.faces)} triangles drawn)"
    fig.suptitle(head)
    handles = [Line2D([], [], color=_KEPT_COLOUR, lw=6, alpha=0.6, label="kept transition"),
               Line2D([], [], color=_FILTERED_COLOUR, lw=6, alpha=0.6, label="filtered transition"),
               Line2D([], [], color="black", lw=6, label="triangle across links")]
    fig.legend(handles=handles, loc="lower center", ncol=3, frameon=False)
    fig.subplots_adjust(left=0.0, right=1.0, bottom=0.06, top=0.9, wspace=0.0)

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    write_bytes_atomic(path_png, buf.getvalue())
    return path_png


def write_json(summary: dict, path: str | os.PathLike) -> Path:
    """Write :func:`summarize`'s dict as JSON, atomically."""
    import json

    path = Path(path)
    write_bytes_atomic(path, json.dumps(summary, indent=2, ensure_ascii=False).encode("utf-8"))
    return path




# ----------------------------------------------------------------------------
# joint settings file
# ----------------------------------------------------------------------------


def joint_settings_entries(mesh: SkinnedMesh, seg: Segmentation) -> list[dict]:
    """One entry per kept transition for :func:`sdfjoint.joints.settings.format_joint_settings`."""
    names = list(mesh.link_names)
    return [{"child": names[t.child], "parent": names[t.parent], "ambiguous": bool(t.ambiguous_order),
             "center": _vec(t.center), "normal": _vec(t.normal)} for t in seg.transitions if t.kept]


def write_joint_settings_for(mesh: SkinnedMesh, seg: Segmentation, path: str | os.PathLike, *,
                             defaults=None) -> Path:
    """Write a joint settings file (§5.2) listing every kept transition's joint with its defaults.

    The file is TOML (``[defaults]`` and one ``[joints."BONE"]`` table per joint,
    its keys commented out), ready to edit and pass to ``sdfjoint carve --joints``.
    """
    from ..joints.settings import write_joint_settings

    return write_joint_settings(path, joint_settings_entries(mesh, seg), defaults=defaults,
                                source=Path(mesh.source).name if mesh.source else "")
