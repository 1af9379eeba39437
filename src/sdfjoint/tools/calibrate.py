"""Calibration plate for a printer: find its clearance d and critical area A_min (§6).

The paper found d and A_min for its printer "by estimating hinges and
ball-and-sockets for a single-transition cylinder with varying radius and for
different offsets d" and printing them: below some d the parts fuse, below some
minimal critical area the joints are brittle. :func:`build_plate` makes that
print: for each joint type, clearance d and cylinder radius R a two-link
skinned cylinder (:func:`sdfjoint.synthetic.skinned_cylinder`) is carved
through the normal pipeline (:func:`sdfjoint.pipeline.run_carve`, with
A_min = CARVE_MIN_AREA so that weak joints are built too), and the specimens are laid out
upright on one plate, each with a raised label tile ("B3": joint type and
specimen number) in front of it. :func:`write_plate` writes the plate
(STL/3MF) and a legend (JSON and CSV) listing each specimen's position, d, R,
joint type, parameters and minimal critical area.

Reading the print: the smallest d whose joints all move is the printer's d;
the smallest minimal critical area whose joints survive being moved hard is
its A_min (``sdfjoint carve --clearance D --min-area A``).
"""

from __future__ import annotations

import csv
import io
import json
import logging
import math
import os
import tempfile
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from ..tolerances import defaults
from ..errors import SettingsError

log = logging.getLogger(__name__)

Progress = Callable[[str, float], None]

#: Ball-and-socket min areas of the default radii, as multiples of the printer's A_min.
AREA_FACTORS = (0.5, 1.0, 2.0)
#: Default clearances as multiples of the printer's d.
CLEARANCE_FACTORS = (2 / 3, 1.0, 4 / 3)
#: A_min the specimens are carved with: next to nothing, so that weak joints are built too.
CARVE_MIN_AREA = 0.01
#: Checks of the carve a specimen must pass to go on the plate (the others are noted in the legend).
CORE_CHECKS = ("parts", "watertight", "gap", "inside input")
#: Space between specimens on the plate (mm).
GAP_MM = 4.0


@dataclass
class Specimen:
    """One single-transition cylinder of the plate (mm, mm², degrees)."""

    index: int
    label: str
    type: str
    clearance: float
    radius: float
    length: float
    x: float = 0.0
    y: float = 0.0
    built: bool = False
    reason: str = ""
    parts: int = 0
    r_max: float | None = None
    min_area: float | None = None
    areas: list = field(default_factory=list)
    params: dict = field(default_factory=dict)
    checks: dict = field(default_factory=dict)
    label_xy: tuple | None = None


@dataclass
class CalibrationPlate:
    """The plate's mesh (mm, Z up, on z = 0), its parts and the specimens' legend."""

    mesh: object
    face_part: np.ndarray
    specimens: list[Specimen]
    settings: dict

    @property
    def n_parts(self) -> int:
        return int(self.face_part.max()) + 1 if len(self.face_part) else 0

    def legend(self) -> dict:
        """JSON-able legend: settings, how to read the print, and each specimen."""
        return {"settings": self.settings,
                "how_to_read": "try each joint: the smallest clearance d whose joints all move is the printer's "
                               "d; the smallest minimal critical area whose joints do not break when moved "
                               "hard is its A_min (sdfjoint carve --clearance D --min-area A)",
                "parts": self.n_parts,
                "specimens": [asdict(s) for s in self.specimens]}


def default_clearances(d: float) -> list[float]:
    """Clearances around the printer's d (d·CLEARANCE_FACTORS, rounded to 0.05 mm)."""
    return sorted({round(max(round(d * f / 0.05) * 0.05, 0.05), 3) for f in CLEARANCE_FACTORS})


def radius_for_area(area: float, d: float, *, beta_deg: float = defaults.beta_deg) -> float:
    """Cylinder radius whose ball-and-socket (eq. 4, r_max = R) has minimal critical area ``area``."""
    from ..joints.ball import optimize_ball_socket

    beta = math.radians(beta_deg)

    def f(r):
        return optimize_ball_socket(r, d, beta=beta, a_min=0.0).min_area

    lo, hi = 1.5 * d, max(4 * d, 2.0)
    while f(hi) < area:
        hi *= 2
        if hi > 500:
            raise SettingsError(f"no radius gives a minimal critical area of {area:g} mm² with d = {d:g} mm")
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if f(mid) < area else (lo, mid)
    return hi


def default_radii(d: float, a_min: float) -> list[float]:
    """Radii whose ball joints at d have min areas of about A_min · AREA_FACTORS (0.1 mm steps)."""
    a_min = a_min if a_min > 0 else 10.0
    return sorted({round(radius_for_area(a_min * f, d) + 0.05, 1) for f in AREA_FACTORS})


def _parse_list(value, name: str) -> list[float]:
    if isinstance(value, str):
        try:
            value = [float(x) for x in value.replace(",", " ").split()]
        except ValueError:
            raise SettingsError(f"{name} must be numbers separated by commas, got '{value}'", param=name) from None
    out = [float(x) for x in value]
    if not out or not all(math.isfinite(x) and x > 0 for x in out):
        raise SettingsError(f"{name} must be positive numbers (mm), got {value!r}", param=name)
    return sorted(set(out))


def plan(*, clearance: float, min_area: float, clearances=None, radii=None, types=("ball", "hinge"),
         voxel: float | None = None, max_specimens: int = 60) -> tuple[list[Specimen], float]:
    """The specimens of a plate (type × d × R) and the voxel to carve them with.

    Defaults: d·CLEARANCE_FACTORS, radii whose ball joints reach A_min·AREA_FACTORS,
    voxel = smallest d / 2.
    """
    from ..joints.registry import joint_type_names

    ds = _parse_list(clearances, "clearances") if clearances is not None else default_clearances(clearance)
    types = list(dict.fromkeys(types.split(",") if isinstance(types, str) else types))
    for t in types:
        if t not in joint_type_names():
            raise SettingsError(f"types must list joint types of {', '.join(joint_type_names())}, got '{t}'", param="types")
    rs = _parse_list(radii, "radii") if radii is not None else default_radii(clearance, min_area)
    v = float(voxel) if voxel is not None else round(min(ds) / 2, 4)
    if not (math.isfinite(v) and 0 < v < min(ds)):
        raise SettingsError(f"voxel must be > 0 and below the smallest clearance {min(ds):g} mm, got {v:g}",
                            param="voxel")
    if min(rs) <= min(ds) * 1.5:
        raise SettingsError(f"radii: {min(rs):g} mm is too thin for a joint with d = {min(ds):g} mm", param="radii")
    n = len(types) * len(ds) * len(rs)
    if n > max_specimens:
        raise SettingsError(f"{n} specimens ({len(types)} types × {len(ds)} clearances × {len(rs)} radii) are more "
                            f"than {max_specimens}: give fewer --clearances or --radii")
    out = []
    for t in types:
        for r in rs:
            for d in ds:
                k = len(out) + 1
                out.append(Specimen(index=k, label=f"{t[0].upper()}{k}", type=t, clearance=d, radius=r,
                                    length=round(max(4 * r + 6, 14.0), 3)))
    return out, v


def build_plate(printer, *, clearances=None, radii=None, types=("ball", "hinge"), voxel: float | None = None,
                beta_deg: float = defaults.beta_deg, labels: bool = True, gap: float = GAP_MM,
                progress: Progress | None = None) -> CalibrationPlate:
    """Carve every specimen of :func:`plan` and lay them out on one plate (§6).

    Parameters
    ----------
    printer : PrinterSettings or PrinterProfile
        Gives the default clearances (around its d), radii (around its A_min)
        and r_b; each specimen is carved with A_min = CARVE_MIN_AREA so weak joints
        are built.
    clearances, radii : list of float or str, keyword-only
        Override the defaults (mm; a string "0.2,0.3" works too).
    types : sequence of {'ball', 'hinge'}, keyword-only
    voxel : float, keyword-only
        Grid voxel (mm); default: the smallest clearance / 2.
    beta_deg : float, keyword-only
        Opening range of the ball-and-sockets (§5.2).
    labels : bool, keyword-only
        Put a raised label tile ("B3") in front of each specimen.
    progress : callable(stage, fraction), keyword-only

    Returns
    -------
    CalibrationPlate
        Specimens that could not be built (no feasible joint, a failed core
        check: parts, watertight, gap, containment) are listed in the legend
        with the reason but left off the plate; one that failed only the range
        sweep or capture check goes on the plate with that noted.
    """
    from ..mesh.extract import PrintMesh
    from ..pipeline import CarveSettings, PrinterSettings, run_carve
    from ..joints.settings import JointSpec
    from ..synthetic import skinned_cylinder

    specs, v = plan(clearance=printer.clearance, min_area=printer.min_area, clearances=clearances, radii=radii,
                    types=types, voxel=voxel)
    if not 0 <= beta_deg < 90:
        raise SettingsError(f"beta_deg must be in [0, 90) degrees, got {beta_deg:g}", param="beta_deg")
    meshes: list[tuple[Specimen, object, np.ndarray]] = []
    with tempfile.TemporaryDirectory(prefix="sdfjoint-calibrate-") as tmp:
        for i, s in enumerate(specs):
            stage = f"specimen {s.index}/{len(specs)}: {s.type}, d {s.clearance:g} mm, R {s.radius:g} mm"
            if progress:
                progress(stage, 0.0)
            glb = skinned_cylinder(Path(tmp) / f"s{s.index}.glb", n_links=2, radius=s.radius, length=s.length,
                                   segments=max(48, int(2 * math.pi * s.radius / 0.4)), seed=None)
            settings = CarveSettings(
                height=s.length, voxel=v,
                printer=PrinterSettings(clearance=s.clearance, min_area=CARVE_MIN_AREA,
                                        bump_radius=printer.bump_radius,
                                        name=printer.name),
                opening_range_deg=beta_deg, default_joint=JointSpec(type=s.type, beta_deg=beta_deg))
            res = run_carve(glb, settings)
            rep = res.report
            js = rep["joints"]
            j = js[0] if js else None
            if j is not None:
                s.r_max = j.get("r_max")
                s.min_area = j.get("min_area_mm2")
                s.areas = j.get("areas_mm2", [])
                s.params = {k: j[k] for k in ("r", "h") if j.get(k) is not None}
                pcj = rep.get("print_checks", {}).get("joints") or [{}]
                s.params.update(pcj[0].get("params", {}))  # every parameter of the joint type (audit.py)
            o = rep["output"]
            s.parts = int(o["parts"])
            po = rep.get("print_checks", {}).get("overall", {})  # range sweep, capture (audit.py)
            s.checks = {"parts": bool(o["parts_match"]), "watertight": bool(o["all_watertight"]),
                        "gap": bool(o["gap_ok"]), "inside input": bool(o["inside_input_ok"])}
            s.checks.update({name: bool(po[key]) for name, key in (
                ("joint parts", "joints_separate"), ("range", "range_ok"), ("capture", "capture_ok"),
                ("manifold", "manifold")) if key in po})
            failed = [k for k in CORE_CHECKS if not s.checks[k]]
            flagged = [k for k, ok in s.checks.items() if not ok and k not in CORE_CHECKS]
            if j is None:
                s.reason = "no joint location found"
            elif not j["accepted"]:
                s.reason = j["reason"]
            elif failed:
                s.reason = f"the carve failed its checks ({', '.join(failed)})"
            else:
                s.built = True
                meshes.append((s, res.mesh, res.face_part))
                if flagged:  # printed anyway: the print is the experiment
                    s.reason = f"on the plate, but the carve's print checks failed: {', '.join(flagged)}"
            if progress:
                progress(stage, 1.0)
            log.info("%s: %s", stage, "built" if s.built else s.reason)
    built = [s for s in specs if s.built]
    if not built:
        raise SettingsError("no specimen could be built: " + "; ".join(f"{s.label}: {s.reason}" for s in specs))
    # lay out: one row per (type, R), one column per d
    rows = sorted({(s.type, s.radius) for s in built}, key=lambda k: (k[0] != "ball", k[1]))
    cols = sorted({s.clearance for s in built})
    rmax = max(s.radius for s in built)
    tile = _LABEL_TILE if labels else (0.0, 0.0)
    px = max(2 * rmax, tile[0]) + gap
    py = 2 * rmax + (tile[1] + gap / 2 if labels else 0.0) + gap
    verts, faces, fparts = [], [], []
    nv = npart = 0
    for s, mesh, fp in meshes:
        ri, ci = rows.index((s.type, s.radius)), cols.index(s.clearance)
        s.x, s.y = round(ci * px, 3), round(-ri * py, 3)
        parts_here = [(mesh.vertices + [s.x, s.y, 0.0], mesh.faces, fp)]
        if labels:
            lm = label_mesh(s.label)
            lx, ly = s.x, s.y - rmax - gap / 2 - tile[1] / 2
            s.label_xy = (round(lx, 3), round(ly, 3))
            parts_here.append((lm.vertices + [lx, ly, 0.0], lm.faces, np.zeros(len(lm.faces), dtype=np.int64)))
        for V, F, P in parts_here:
            verts.append(V)
            faces.append(F + nv)
            fparts.append(P + npart)
            nv += len(V)
            npart += int(P.max()) + 1 if len(P) else 0
    plate = PrintMesh(np.concatenate(verts), np.concatenate(faces))
    settings = {"printer": printer.name, "printer_clearance_mm": printer.clearance,
                "printer_min_area_mm2": printer.min_area, "voxel_mm": v, "range_deg": beta_deg,
                "clearances_mm": cols, "radii_mm": sorted({s.radius for s in specs}),
                "types": list(dict.fromkeys(s.type for s in specs)), "labels": labels,
                "layout": "one row per joint type and radius R, one column per clearance d (x grows with d); "
                          "each label tile lies in front (-y) of its specimen"}
    return CalibrationPlate(plate, np.concatenate(fparts), specs, settings)


def legend_csv(plate: CalibrationPlate) -> str:
    """The legend as CSV: one row per specimen."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["label", "type", "clearance_mm", "radius_mm", "length_mm", "x_mm", "y_mm", "built", "parts",
                "r_max_mm", "min_area_mm2", "reason"])
    for s in plate.specimens:
        w.writerow([s.label, s.type, s.clearance, s.radius, s.length, s.x if s.built else "",
                    s.y if s.built else "", s.built, s.parts, s.r_max, s.min_area, s.reason])
    return buf.getvalue()


def legend_text(plate: CalibrationPlate) -> str:
    """A readable table of the specimens (what ``sdfjoint calibrate`` prints)."""
    st = plate.settings
    lines = [f"calibration plate: printer {st['printer']}, voxel {st['voxel_mm']:g} mm, range {st['range_deg']:g}°, "
             f"{sum(s.built for s in plate.specimens)} specimens, {plate.n_parts} parts",
             f"  {'label':<6} {'type':<6} {'d (mm)':>7} {'R (mm)':>7} {'r_max':>6} {'min area (mm²)':>15}  "
             f"{'x, y (mm)':<16}"]
    for s in plate.specimens:
        if s.built:
            lines.append(f"  {s.label:<6} {s.type:<6} {s.clearance:7.2f} {s.radius:7.2f} {s.r_max:6.2f} "
                         f"{s.min_area:15.2f}  {s.x:.1f}, {s.y:.1f}" + (f"  ({s.reason})" if s.reason else ""))
        else:
            lines.append(f"  {s.label:<6} {s.type:<6} {s.clearance:7.2f} {s.radius:7.2f}   not on the plate: {s.reason}")
    return "\n".join(lines)


def write_plate(plate: CalibrationPlate, path: str | os.PathLike, *, legend: str | os.PathLike | None = None) -> tuple[Path, Path, Path]:
    """Write the plate mesh (.stl/.3mf) and its legend (JSON and a CSV beside it), atomically.

    Returns (mesh path, JSON legend path, CSV legend path).
    """
    from ..io.atomic import write_bytes_atomic
    from ..mesh.extract import write_mesh

    p = Path(path)
    lj = Path(legend) if legend is not None else p.with_name(p.stem + ".legend.json")
    lc = lj.with_suffix(".csv")
    write_mesh(plate.mesh, p, name="sdfjoint calibration plate")
    write_bytes_atomic(lj, json.dumps(plate.legend(), indent=2, ensure_ascii=False).encode("utf-8"))
    write_bytes_atomic(lc, legend_csv(plate).encode("utf-8"))
    return p, lj, lc


# ----------------------------------------------------------------------------
# label tiles: raised 5×7 pixel text on a thin base, meshed by marching cubes
# ----------------------------------------------------------------------------

#: the label font: 5 columns × 7 rows per character, top row first ("#" a raised pixel)
_GLYPHS = """
    0     1     2     3     4     5     6     7     8     9     B     H
    .###. ..#.. .###. ####. ...#. ##### ..##. ##### .###. .###. ####. #...#
    #...# .##.. #...# ....# ..##. #.... .#... ....# #...# #...# #...# #...#
    #..## ..#.. ....# ....# .#.#. ####. #.... ...#. #...# #...# #...# #...#
    #.#.# ..#.. ...#. .###. #..#. ....# ####. ..#.. .###. .#### ####. #####
    ##..# ..#.. ..#.. ....# ##### ....# #...# .#... #...# ....# #...# #...#
    #...# ..#.. .#... ....# ...#. #...# #...# .#... #...# ...#. #...# #...#
    .###. .###. ##### ####. ...#. .###. .###. .#... .###. .##.. ####. #...#
"""


def _font(glyphs: str) -> dict[str, tuple[str, ...]]:
    """Each character of :data:`_GLYPHS` as its 7 rows of "0"/"1" pixels."""
    head, *rows = [line.split() for line in glyphs.strip().splitlines()]
    return {c: tuple(r[k].replace(".", "0").replace("#", "1") for r in rows) for k, c in enumerate(head)}


_FONT = _font(_GLYPHS)
_PIXEL = 0.5  # mm per font pixel
_BASE = 0.8  # tile thickness (mm)
_RAISE = 0.6  # height of the letters above the tile (mm)
_MARGIN = 1.0  # tile border around the text (mm)
#: Size of a label tile of up to 3 characters (x, y), mm.
_LABEL_TILE = (3 * 6 * _PIXEL - _PIXEL + 2 * _MARGIN, 7 * _PIXEL + 2 * _MARGIN)


def label_mesh(text: str, *, voxel: float = 0.1):
    """A watertight label tile with ``text`` raised on it (mm, centred on x = y = 0, on z = 0)."""
    from skimage.measure import marching_cubes

    from ..mesh.extract import PrintMesh

    glyphs = [_FONT[c] for c in text.upper() if c in _FONT]
    if len(glyphs) != len(text):
        raise SettingsError(f"label '{text}' has characters the label font lacks (it has {''.join(_FONT)})")
    w_px = 6 * len(glyphs) - 1
    W = max(w_px * _PIXEL + 2 * _MARGIN, _LABEL_TILE[0])
    Hh = _LABEL_TILE[1]
    x0 = -(w_px * _PIXEL) / 2
    y0 = 7 * _PIXEL / 2
    pad = 2 * voxel
    # samples off the boxes' faces (an offset of 0.37 voxel), so no sample is exactly on the surface
    # and marching cubes gives no degenerate triangles or coincident vertices
    off = 0.37 * voxel
    xs = np.arange(-W / 2 - pad + off, W / 2 + pad + voxel / 2, voxel)
    ys = np.arange(-Hh / 2 - pad + off, Hh / 2 + pad + voxel / 2, voxel)
    zs = np.arange(-pad + off, _BASE + _RAISE + pad + voxel / 2, voxel)
    X, Y, Z = np.meshgrid(xs, ys, zs, indexing="ij")
    # signed distance (negative inside) of tile ∪ letter pixels, as a min over boxes
    sdf = _box_sdf(X, Y, Z, (0.0, 0.0, _BASE / 2), (W / 2, Hh / 2, _BASE / 2))
    half = _PIXEL / 2 + 0.01  # neighbouring pixels overlap a little: one solid per letter
    for g, rows in enumerate(glyphs):
        for r, row in enumerate(rows):
            for c, on in enumerate(row):
                if on == "1":
                    cx = x0 + (6 * g + c + 0.5) * _PIXEL
                    cy = y0 - (r + 0.5) * _PIXEL
                    i = slice(max(int((cx - xs[0] - 3 * _PIXEL) / voxel), 0), int((cx - xs[0] + 3 * _PIXEL) / voxel) + 1)
                    j = slice(max(int((cy - ys[0] - 3 * _PIXEL) / voxel), 0), int((cy - ys[0] + 3 * _PIXEL) / voxel) + 1)
                    box = _box_sdf(X[i, j], Y[i, j], Z[i, j], (cx, cy, _BASE + _RAISE / 2 - 0.05),
                                   (half, half, _RAISE / 2 + 0.05))
                    np.minimum(sdf[i, j], box, out=sdf[i, j])
    sdf[np.abs(sdf) < 1e-6 * voxel] = 1e-6 * voxel
    v, f, _, _ = marching_cubes(sdf, level=0.0, spacing=(voxel, voxel, voxel))
    v += [xs[0], ys[0], zs[0]]
    v[:, 2] = np.maximum(v[:, 2], 0.0)
    m = PrintMesh(v, f[:, ::-1])  # skimage's triangles face inward for negative-inside data
    if m.volume() < 0:
        m = PrintMesh(v, f)
    return m


def _box_sdf(X, Y, Z, c, h):
    qx, qy, qz = np.abs(X - c[0]) - h[0], np.abs(Y - c[1]) - h[1], np.abs(Z - c[2]) - h[2]
    out = np.sqrt(np.maximum(qx, 0) ** 2 + np.maximum(qy, 0) ** 2 + np.maximum(qz, 0) ** 2)
    return out + np.minimum(np.maximum(np.maximum(qx, qy), qz), 0.0)
