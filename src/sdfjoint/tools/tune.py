"""Which voxel size to carve with: ``sdfjoint tune CHARACTER --printer P -o plot.png``.

The voxel edge of the signed distance grids (§3.1) trades accuracy for time
and memory. For one character at one printed height this module tells

* what each voxel size can resolve: the clearance d between moving parts
  needs voxel < d (d/2 or finer recommended, so a gap spans two voxels); a
  voxel finer than the printer's own dot prints nothing finer. A printer's
  dot is 25.4 / DPI mm; the paper's Objet Connex 500 prints at 600 DPI in x
  and y and 1600 DPI in z (§6), 0.042 mm and 0.016 mm;
* the geometric error of the carved surface against the input: the
  fabrication grid is built and meshed (marching cubes) at a few coarse
  voxel sizes and the distance of every mesh vertex to the input's exposed
  surface measured (:class:`~sdfjoint.mesh.query.MeshQuery`); finer sizes are
  extrapolated with the power law fitted to the measurements;
* the grid's memory and an estimate of the time: both grow with the bricks
  near the surface, ``bricks(v) = bricks(v0) (v0 / v)²``, scaled from the
  measured runs (the time is that of the stages that grow with the surface:
  fabrication grid and mesh).
"""

from __future__ import annotations

import logging
import math
import re
import time
from dataclasses import asdict, dataclass, field

import numpy as np

from ..errors import SettingsError

log = logging.getLogger(__name__)

MM_PER_INCH = 25.4

#: Printer resolutions (DPI along x, y, z) known from the paper (§6: Objet Connex 500).
PRINTER_DPI: dict[str, tuple[float, float, float]] = {
    "objet-veroclear": (600.0, 600.0, 1600.0),
    "objet-veroblack": (600.0, 600.0, 1600.0),
    "objet-abs-like": (600.0, 600.0, 1600.0),
}


def dot_mm(dpi: float) -> float:
    """Size of one printer dot in mm: 25.4 / DPI."""
    return MM_PER_INCH / float(dpi)


def parse_dpi(text: str) -> tuple[float, float, float]:
    """``"600x600x1600"`` (or one number for all axes) -> (x, y, z) DPI; SettingsError otherwise."""
    parts = re.split(r"[x×,]", str(text).strip().lower())
    try:
        vals = [float(p) for p in parts]
    except ValueError:
        vals = []
    if len(vals) == 1:
        vals = vals * 3
    if len(vals) != 3 or not all(math.isfinite(v) and v > 0 for v in vals):
        raise SettingsError(f"--dpi must be like 600x600x1600 (x, y, z dots per inch), got '{text}'")
    return tuple(vals)  # type: ignore[return-value]


def printer_dpi(name: str) -> tuple[float, float, float]:
    """The resolution of printer profile ``name``; SettingsError when it is not known."""
    from ..printers import get_printer

    get_printer(name)
    if name not in PRINTER_DPI:
        raise SettingsError(f"the resolution of printer '{name}' is not known; pass --dpi XxYxZ "
                            "(dots per inch of your machine)")
    return PRINTER_DPI[name]


def candidate_voxels(d: float, dot: float, *, ratio: float = 1.5) -> list[float]:
    """Voxel sizes worth using: d/2 down to the printer's dot, a factor ``ratio`` apart."""
    if not (d > 0 and dot > 0):
        raise SettingsError(f"clearance and printer dot must be > 0 mm, got {d:g} and {dot:g}")
    out, v = [], d / 2
    while v > dot * 1.0001:
        out.append(v)
        v /= ratio
    out.append(min(dot, d / 2))
    return sorted({round(x, 5) for x in out}, reverse=True)


@dataclass
class Measurement:
    """One measured build at ``voxel`` (mm): error (mm), bricks, memory (bytes), seconds."""

    voxel: float
    bricks: int
    nbytes: int
    seconds: float
    error_mean: float
    error_rms: float
    error_max: float
    vertices: int


@dataclass
class VoxelOption:
    """What one voxel size gives (measured or estimated)."""

    voxel: float
    resolves_clearance: bool
    gap_voxels: float
    printer_dots_xy: float
    bricks: int
    memory_mb: float
    seconds: float
    error_mean: float
    error_max: float
    measured: bool
    note: str = ""


@dataclass
class TuneResult:
    """Voxel options for a character at a height on a printer (mm, s, MB)."""

    path: str
    height: float
    d: float
    dpi: tuple[float, float, float]
    dot_xy: float
    dot_z: float
    measurements: list[Measurement]
    options: list[VoxelOption]
    error_exponent: float
    recommended: float
    notes: list[str] = field(default_factory=list)

    def to_dict(self) -> dict:
        return asdict(self)


def measure(vertices, faces, voxel: float, *, max_bytes: int = 8 * 2**30) -> Measurement:
    """Build the fabrication grid at ``voxel``, mesh it, measure its distance to the input."""
    from ..mesh.query import MeshQuery
    from ..mesh.extract import extract_mesh
    from ..solid.fabrication import build_fabrication_grid
    from ..rig.locate import exposed_faces

    t = time.perf_counter()
    fab = build_fabrication_grid(vertices, faces, voxel=voxel, max_bytes=max_bytes)
    mesh = extract_mesh(fab.grid)
    secs = time.perf_counter() - t
    surface = exposed_faces(vertices, faces, fab.grid)  # buried faces of overlapping pieces are no surface
    q = MeshQuery(vertices, surface if len(surface) else faces)
    dist = q.distance(mesh.vertices)
    return Measurement(voxel=float(voxel), bricks=int(fab.grid.n_bricks), nbytes=int(fab.grid.nbytes),
                       seconds=float(secs), error_mean=float(dist.mean()),
                       error_rms=float(np.sqrt((dist ** 2).mean())), error_max=float(dist.max()),
                       vertices=int(len(mesh.vertices)))


def _warm_up() -> None:
    """Compile (or load) the numba kernels on a tetrahedron, so no measurement times the compiler."""
    v = np.array([[0, 0, 0], [4, 0, 0], [0, 4, 0], [0, 0, 4]], dtype=np.float64)
    f = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]], dtype=np.int64)
    measure(v, f, 0.5)


def _fit_power(x: np.ndarray, y: np.ndarray, default: float) -> tuple[float, float]:
    """y = c x^p fitted in log space; (c, p). One point: p = ``default``."""
    x, y = np.asarray(x, float), np.maximum(np.asarray(y, float), 1e-12)
    if len(x) >= 2 and np.ptp(np.log(x)) > 1e-9:
        p, lc = np.polyfit(np.log(x), np.log(y), 1)
        return float(math.exp(lc)), float(p)
    return float(y[0] / x[0] ** default), float(default)


def tune(path, *, height: float, d: float, dpi: tuple[float, float, float], measure_voxels=None,
         budget_s: float = 30.0, max_bytes: int = 8 * 2**30, progress=None) -> TuneResult:
    """Voxel sizes worth using for the character at ``path`` printed ``height`` mm tall.

    Measures at the coarsest candidates (or ``measure_voxels``) while the
    estimated time of the next one stays within ``budget_s``; see the module
    docstring for what is measured and what is estimated.
    """
    from ..io.load import load_skinned

    if not (math.isfinite(d) and d > 0):
        raise SettingsError(f"clearance must be > 0 mm, got {d:g}", param="clearance")
    dot_xy = dot_mm(max(dpi[0], dpi[1]))  # the finer of x and y
    dot_z = dot_mm(dpi[2])
    mesh = load_skinned(path, height=height)
    V, F = mesh.vertices, mesh.faces
    cands = candidate_voxels(d, dot_xy)
    todo = sorted(measure_voxels, reverse=True) if measure_voxels else cands[:3]
    for v in todo:
        if not (0 < v < d):
            raise SettingsError(f"measured voxel sizes must lie in (0, d = {d:g}) mm, got {v:g}")
    _warm_up()
    ms: list[Measurement] = []
    for v in todo:
        if ms and not measure_voxels:
            m0 = ms[-1]
            est = m0.seconds * (m0.voxel / v) ** 2
            if est > budget_s:
                log.info("tune: skipping the measurement at %.4g mm (about %.0f s)", v, est)
                break
        if progress:
            progress(f"measure {v:g} mm", 0.0)
        ms.append(measure(V, F, v, max_bytes=max_bytes))
        if progress:
            progress(f"measure {v:g} mm", 1.0)
    xs = np.array([m.voxel for m in ms])
    ce, pe = _fit_power(xs, [m.error_mean for m in ms], 1.0)
    cx, px = _fit_power(xs, [m.error_max for m in ms], 1.0)
    # bricks, memory and time grow with the surface: (v0 / v)^2 from the finest measurement
    ref = ms[-1]
    options = []
    for v in sorted(set(cands) | set(float(x) for x in xs), reverse=True):
        m = next((m for m in ms if abs(m.voxel - v) < 1e-9), None)
        scale = (ref.voxel / v) ** 2
        bricks = m.bricks if m else int(round(ref.bricks * scale))
        nbytes = m.nbytes if m else ref.nbytes * scale
        secs = m.seconds if m else ref.seconds * scale
        err = m.error_mean if m else ce * v ** pe
        emax = m.error_max if m else cx * v ** px
        notes = []
        if v >= d:
            notes.append("cannot resolve d")
        elif v > d / 2:
            notes.append("coarser than d/2")
        if v < dot_xy * 0.999:
            notes.append("finer than the printer's dot")
        options.append(VoxelOption(voxel=float(v), resolves_clearance=bool(v < d), gap_voxels=d / v,
                                   printer_dots_xy=v / dot_xy, bricks=int(bricks),
                                   memory_mb=float(nbytes) / 2**20, seconds=float(secs),
                                   error_mean=float(err), error_max=float(emax), measured=m is not None,
                                   note=", ".join(notes)))
    # recommended: the coarsest voxel at d/2 or finer whose largest error is within one printer dot (xy)
    ok = [o for o in options if o.resolves_clearance and o.voxel <= d / 2 and o.error_max <= dot_xy]
    rec = max(ok, key=lambda o: o.voxel).voxel if ok else min(o.voxel for o in options)
    notes = [f"time is that of the fabrication grid and mesh, scaled by surface bricks from the "
             f"{ref.voxel:g} mm run; the whole carve takes longer (joints, checks)",
             f"errors below {min(xs):g} mm are extrapolated (mean error ~ voxel^{pe:.2f})"]
    return TuneResult(path=str(path), height=float(height), d=float(d), dpi=tuple(float(x) for x in dpi),
                      dot_xy=dot_xy, dot_z=dot_z, measurements=ms, options=options, error_exponent=pe,
                      recommended=float(rec), notes=notes)


def plot(result: TuneResult, path) -> None:
    """Error and time against voxel size (log-log), the printer's dots and d marked (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..io.atomic import atomic_path

    opts = sorted(result.options, key=lambda o: o.voxel)
    v = np.array([o.voxel for o in opts])
    meas = np.array([o.measured for o in opts])
    fig, ax = plt.subplots(figsize=(7, 4.5), dpi=110)
    e = np.array([o.error_mean for o in opts])
    em = np.array([o.error_max for o in opts])
    ax.plot(v, e, "-", color="C0", label="mean error to the input (mm)")
    ax.plot(v[meas], e[meas], "o", color="C0")
    ax.plot(v[~meas], e[~meas], "o", mfc="none", color="C0")
    ax.plot(v, em, "--", color="C0", alpha=0.6, label="largest error (mm)")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("voxel size (mm)")
    ax.set_ylabel("geometric error (mm)", color="C0")
    ax2 = ax.twinx()
    t = np.array([o.seconds for o in opts])
    ax2.plot(v, t, "-", color="C3", label="time (s): grid and mesh")
    ax2.plot(v[meas], t[meas], "s", color="C3")
    ax2.plot(v[~meas], t[~meas], "s", mfc="none", color="C3")
    ax2.set_yscale("log")
    ax2.set_ylabel("time (s)", color="C3")
    from matplotlib.ticker import FuncFormatter, NullFormatter

    ticks = []
    for x in sorted(set(np.round(v, 4)) | {round(result.d, 4)}):
        if not ticks or x > ticks[-1] * 1.12:  # labels of near sizes would overlap
            ticks.append(x)
    ax.set_xticks(ticks)
    ax.xaxis.set_major_formatter(FuncFormatter(lambda x, _: f"{x:.3g}"))
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.tick_params(axis="x", labelsize=7, labelrotation=45)
    ax2.yaxis.set_major_formatter(FuncFormatter(lambda x, _: f"{x:.3g}"))
    ax2.yaxis.set_minor_formatter(FuncFormatter(lambda x, _: f"{x:.2g}"))
    ax2.tick_params(axis="y", which="both", labelsize=7)
    for x, style, text in ((result.dot_xy, ":", f"printer xy dot {result.dot_xy:.3f} mm"),
                           (result.dot_z, "-.", f"printer z dot {result.dot_z:.3f} mm"),
                           (result.d, "-", f"d = {result.d:g} mm"),
                           (result.d / 2, "--", "d/2")):
        ax.axvline(x, color="0.4", ls=style, lw=1)
        ax.text(x, ax.get_ylim()[1], " " + text, rotation=90, va="top", ha="right", fontsize=7, color="0.3")
    ax.axvline(result.recommended, color="C2", lw=2, alpha=0.5)
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, fontsize=7, loc="lower right")
    ax.set_title(f"{result.path.split('/')[-1]} at {result.height:g} mm: filled = measured, "
                 f"hollow = estimated; green = suggested", fontsize=8)
    fig.tight_layout()
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)


def format_table(result: TuneResult) -> str:
    """The options as a text table (what the CLI prints)."""
    dpi = "x".join(f"{x:g}" for x in result.dpi)
    lines = [f"sdfjoint tune {result.path}: height {result.height:g} mm, d {result.d:g} mm, printer "
             f"{dpi} DPI (dot {result.dot_xy:.4f} mm in xy, {result.dot_z:.4f} mm in z)",
             f"  {'voxel':>8} {'d/voxel':>7} {'dots':>5} {'bricks':>9} {'memory':>9} {'time':>8} "
             f"{'mean err':>9} {'max err':>8}"]
    for o in result.options:
        lines.append(f"  {o.voxel:8.4f} {o.gap_voxels:7.1f} {o.printer_dots_xy:5.2f} {o.bricks:9d} "
                     f"{o.memory_mb:7.1f}MB {o.seconds:7.1f}s {o.error_mean:9.5f} {o.error_max:8.4f}"
                     f" {'measured' if o.measured else 'estimate'}"
                     + (f"  ({o.note})" if o.note else ""))
    lines.append(f"suggested --voxel {result.recommended:g} (the coarsest at d/2 or finer whose largest "
                 "error is within one printer dot)")
    lines += [f"note: {n}" for n in result.notes]
    return "\n".join(lines)
