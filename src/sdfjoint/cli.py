"""Command line: ``sdfjoint carve CHARACTER.glb -o OUT.stl``.

A thin layer: parse, call the library, print a summary; any
:class:`~sdfjoint.errors.SdfjointError` becomes one line on stderr and exit
status 2; nothing is written unless the whole run succeeded.
"""

from __future__ import annotations

import argparse
import gc
import json
import logging
import sys
import time
from pathlib import Path

from .io.atomic import write_bytes_atomic
from .errors import SdfjointError, SettingsError
from .summary import fixes_for, print_checks_lines, summary
from .tolerances import defaults

OUTPUT_SUFFIXES = (".stl", ".3mf", ".ply")

#: the command line's option for each library parameter a SettingsError may name
FLAGS = {"height": "--height", "voxel": "--voxel", "clearance": "--clearance", "min_area": "--min-area",
         "bump_radius": "--bump-radius", "opening_range_deg": "--range", "degeneracy_factor": "--degeneracy-factor",
         "floating": "--floating", "centres": "--centres", "scale_factor": "--scale-factor",
         "max_error": "--max-error", "max_triangles": "--max-triangles", "clearances": "--clearances",
         "radii": "--radii", "types": "--types", "beta_deg": "--range", "rig": "--rig"}


#: each command's --help description, one paragraph per command
_ABOUT = """
sdfjoint
    Turn a skinned character into a print-in-place articulated mesh (Bächer et al., SIGGRAPH
    2012).

carve
    Load a skinned character (glTF, FBX, COLLADA), find its joints from the skinning weights,
    carve print-in-place ball-and-socket joints, and write one printable mesh (millimetres, Z
    up, standing on z = 0) plus a JSON report.

inspect
    Load a skinned character (glTF, FBX, COLLADA) and segment it into rigid links (§5.1): print
    the meshes, skins and link tree found, the unit scale, the pieces left out and the
    transitions kept or filtered, and draw the segmentation as a PNG.

kernels
    Without options: where the compiled kernels are cached and how many a run would still
    compile. --compile compiles every kernel into the cache with all cores (scripts/setup does);
    --clear empties it.

verify
    Re-run the print checks of 'sdfjoint carve' on the written mesh and its report alone: the
    mesh is re-voxelised, its parts counted against the report, every part checked watertight
    and manifold, the gaps between parts measured, and every joint of the report swept through
    its range and pulled on (capture). Exit status 1 with one line per failed check.

tune
    For a character at a printed height: the voxel sizes worth using, what each resolves (the
    clearance d needs voxel < d), the geometric error against the input measured at a few coarse
    voxel sizes (finer ones extrapolated), grid memory and an estimate of the time, and a plot
    of error and time against voxel size with the printer's resolution marked.

calibrate
    Carve single-transition cylinders with ball-and-sockets (and hinges, where built) over a
    range of clearances d and radii, lay them out on one plate with a label tile in front of
    each, and write the plate plus a legend (JSON and CSV: each specimen's label, position, d,
    radius, joint type and minimal critical area). Print it and move every joint: the smallest d
    whose joints all move is your printer's d, the smallest minimal critical area that does not
    break is its A_min (carve --clearance D --min-area A).
"""


def _about(command: str) -> str:
    """The ``--help`` description of ``command`` (its paragraph of :data:`_ABOUT`)."""
    paras = {}
    for para in _ABOUT.strip().split("\n\n"):
        head, _, body = para.partition("\n")
        paras[head.strip()] = " ".join(body.split())
    return paras[command]


def error_line(exc: SdfjointError) -> str:
    """The one line an error prints: a library parameter's name at its start becomes the CLI's option."""
    msg = str(exc)
    param = exc.param if isinstance(exc, SettingsError) else None
    if param in FLAGS and msg.startswith(param):
        msg = FLAGS[param] + msg[len(param):]
    return msg


def _build_parser() -> argparse.ArgumentParser:
    from .joints.registry import joint_type_names
    from .rig.presets import MODES as PRESET_MODES

    p = argparse.ArgumentParser(
        prog="sdfjoint",
        description=_about("sdfjoint"))
    p.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")

    c = _command(sub, "carve", "carve ball-and-socket joints into a skinned character")
    c.add_argument("input", help="skinned character: glTF 2.0 (.glb, or .gltf with embedded or "
                                 "side-by-side buffers), or FBX / COLLADA (.fbx, .dae) through assimp")
    c.add_argument("-o", "--output", required=True,
                   help="print mesh to write: .stl (binary), .3mf (compressed, one object per part) or "
                        ".ply (binary); units: mm")
    c.add_argument("--format", choices=("stl", "3mf", "ply"), default=None,
                   help="format of the print mesh, whatever the suffix of --output (default: the suffix's)")
    c.add_argument("--split-parts", default=None, metavar="DIR",
                   help="also write one file per part into DIR (OUTPUT's stem + .partNN, same format)")
    c.add_argument("--max-error", type=float, default=None,
                   help="simplify each part of the print within this geometric error, in mm (0 = write the "
                        "raw marching cubes mesh); default: a quarter voxel, at most a quarter of d - voxel")
    c.add_argument("--max-triangles", type=int, default=None,
                   help="a budget for the print's triangles: the error bound is doubled (up to 4x) until "
                        "the print fits")
    c.add_argument("--report", default=None,
                   help="JSON report to write (default: OUTPUT with suffix .report.json)")
    c.add_argument("--height", type=float, default=defaults.height,
                   help="height of the printed character along its up axis, in mm")
    c.add_argument("--voxel", type=float, default=defaults.voxel,
                   help="voxel edge of the signed distance grids, in mm; must be below the "
                        "clearance d (d/2 or finer recommended; compare with your printer's "
                        "resolution: 600 DPI = 0.042 mm)")
    from .printers import DEFAULT_PRINTER, PROFILES

    c.add_argument("--printer", default=DEFAULT_PRINTER, choices=list(PROFILES),
                   help="printer profile setting d, A_min and r_b (§6): "
                        + "; ".join(f"{p.name}: d {p.clearance:g} mm, A_min {p.min_area:g} mm²"
                                    for p in PROFILES.values()))
    for flags, what in ((("--clearance", "-d"), "printer's minimal distance d between moving parts, in mm (§4, §6)"),
                        (("--min-area",), "critical area threshold A_min, in mm²: weaker joints are rejected (§4)"),
                        (("--bump-radius",), "friction bump radius r_b, in mm (§5.3; 0 = no bumps); the number "
                                             "of bumps per joint is the joint settings' 'bumps' (default 6)")):
        c.add_argument(*flags, type=float, default=None, help=what + "; default: the printer profile's")
    c.add_argument("--range", type=float, default=defaults.beta_deg, dest="opening_range",
                   help="opening range β of the default ball-and-socket joints, in degrees (§5.2)")
    c.add_argument("--degeneracy-factor", type=float, default=defaults.degeneracy_factor,
                   help="f of §5.1: a transition whose λ3 >= f·λ2 is degenerate and filtered "
                        "(the paper used 3.5-4.0)")
    c.add_argument("--seed", type=int, default=0,
                   help="seed for the link order of ambiguous transitions (repeatable runs)")
    c.add_argument("--floating", choices=("auto", "keep", "drop", "attach"), default="auto",
                   help="pieces of the solid that float free of the main body (eyes, buckles, lashes): "
                        "auto fuses those within d of the body, drops those too small to print "
                        "(smaller than a ball of cross-section A_min) and keeps the rest as parts; "
                        "keep keeps them all as separate parts, drop drops them all, attach joins "
                        "each with a strut of cross-section A_min")
    c.add_argument("--keep-voids", action="store_true",
                   help="keep sealed cavities inside the solid (by default they are filled: a printer "
                        "traps resin or support in them)")
    c.add_argument("--centres", choices=("scale-axis", "section"), default="scale-axis",
                   help="joint centres: the closest scale-axis point on the transition plane "
                        "(§5.1), or the point of the plane's cross-section with the largest "
                        "inscribed sphere")
    c.add_argument("--scale-factor", type=float, default=defaults.scale_factor,
                   help="s of the scale axis transform (Miklos et al. 2010): larger values "
                        "prune more small branches of the medial axis")
    c.add_argument("--joints", default=None, metavar="SETTINGS.toml",
                   help="joint settings file (§5.2): per bone (the joint's child link) its type "
                        f"({', '.join(joint_type_names())}, none = fuse), ranges, frame rotation and link order, over "
                        "[defaults]; write one to edit with 'sdfjoint inspect INPUT --write-joints FILE'")
    c.add_argument("--ranges-from-animation", action="store_true",
                   help="joint types, ranges and hinge axes from the file's animations (glTF rotation keys): a "
                        "joint that turns about one axis becomes a hinge about it with the swings seen, the others "
                        "balls with the opening seen; a --joints file's bone tables override it key by key")
    c.add_argument("--rig", default="auto", metavar="|".join(PRESET_MODES),
                   help="rig preset (beyond the paper): auto recognises the rig's naming and makes knees and elbows "
                        "deep hinges folding the way the rest pose bends, hips and shoulders wider balls and the neck "
                        "an elliptical ball; none = the default joints everywhere; a naming forces its preset. Under "
                        "--ranges-from-animation and a --joints file's bone tables (default: auto)")
    c.add_argument("--max-memory", type=float, default=defaults.max_memory_gb,
                   help="refuse to allocate grids larger than this, in GB")
    c.add_argument("--save-grid", default=None, metavar="FILE.vdb",
                   help="also write the carved signed distance grid as an OpenVDB level set "
                        "(needs pyopenvdb)")
    c.add_argument("--allow-failed-checks", action="store_true",
                   help="write the mesh even when a check of the result fails")
    c.add_argument("--quiet", "-q", action="store_true", help="print only errors")
    c.add_argument("--progress", choices=("auto", "always", "never"), default="auto",
                   help="show each stage on stderr as it runs (auto: when stderr is a terminal)")

    i = _command(sub, "inspect", "show what sdfjoint finds in a skinned character (links, transitions)")
    i.add_argument("input", help="skinned character: glTF 2.0 (.glb, .gltf), or FBX / COLLADA through assimp")
    i.add_argument("--height", type=float, default=defaults.height,
                   help="height of the character along its up axis, in mm")
    i.add_argument("--degeneracy-factor", type=float, default=defaults.degeneracy_factor,
                   help="f of §5.1: a transition whose λ3 >= f·λ2 is degenerate and filtered")
    i.add_argument("--seed", type=int, default=0,
                   help="seed for the link order of ambiguous transitions (repeatable runs)")
    i.add_argument("--png", default=None, metavar="OUT.png",
                   help="picture of the segmentation to write (default: INPUT's stem + "
                        ".segmentation.png in the current folder)")
    i.add_argument("--json", default=None, metavar="OUT.json", help="also write the summary as JSON")
    i.add_argument("--write-joints", default=None, metavar="SETTINGS.toml",
                   help="also write a joint settings file listing every kept transition's joint with "
                        "its defaults, ready to edit and pass to 'sdfjoint carve --joints'")
    _add_verify_tune(sub)
    ks = _command(sub, "kernels", "compile the numba kernels ahead of a run, show or clear their cache")
    ks.add_argument("--compile", action="store_true", help="compile every kernel now")
    ks.add_argument("--clear", action="store_true", help="delete the cached kernels")
    ks.add_argument("--jobs", type=int, default=None, help="processes for --compile (default: all cores)")
    _add_calibrate(sub)
    return p


def _command(sub, name: str, help: str) -> argparse.ArgumentParser:
    """A subcommand with its --help description (:data:`_ABOUT`) and the --debug every command has."""
    c = sub.add_parser(name, help=help, description=_about(name),
                       formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    c.add_argument("--debug", action="store_true", help="log details and show tracebacks")
    return c


def _add_verify_tune(sub) -> None:
    """The ``verify`` and ``tune`` subcommands (sdfjoint.checks.files, sdfjoint.tools.tune)."""
    v = _command(sub, "verify", "re-check a carved print from its files (parts, gaps, range, capture, watertight)")
    v.add_argument("mesh", help="the print mesh written by sdfjoint carve (.stl or .3mf)")
    v.add_argument("--report", default=None,
                   help="the carve's JSON report (default: MESH with suffix .report.json)")
    v.add_argument("--voxel", type=float, default=None,
                   help="voxel edge for re-voxelising the mesh, in mm (default: the carve's)")
    v.add_argument("--json", default=None, metavar="OUT.json", help="also write the results as JSON")
    v.add_argument("--quiet", "-q", action="store_true", help="print only failed checks")

    from .printers import DEFAULT_PRINTER, PROFILES

    t = _command(sub, "tune", "which voxel sizes are worth using for a character on a printer")
    t.add_argument("input", help="skinned character (glTF, FBX, COLLADA)")
    t.add_argument("-o", "--output", required=True, metavar="PLOT.png",
                   help="plot of error and time against voxel size to write (PNG)")
    t.add_argument("--printer", default=DEFAULT_PRINTER, choices=list(PROFILES),
                   help="printer profile: clearance d and (for the paper's Objet Connex) resolution")
    t.add_argument("--dpi", default=None, metavar="XxYxZ",
                   help="printer resolution in dots per inch, e.g. 600x600x1600 (the Objet Connex 500 "
                        "of §6); needed for profiles without a known resolution")
    t.add_argument("--height", type=float, default=defaults.height,
                   help="height of the printed character along its up axis, in mm")
    t.add_argument("--clearance", "-d", type=float, default=None, dest="clearance",
                   help="minimal distance d between moving parts, in mm (default: the profile's)")
    t.add_argument("--measure", type=float, nargs="+", default=None, metavar="VOXEL",
                   help="voxel sizes to measure at, in mm (default: the three coarsest candidates "
                        "while each takes less than --budget)")
    t.add_argument("--budget", type=float, default=30.0,
                   help="skip a measurement estimated to take longer than this, in seconds")
    t.add_argument("--json", default=None, metavar="OUT.json", help="also write the table as JSON")


def _add_calibrate(sub) -> None:
    """The ``calibrate`` subcommand (sdfjoint.tools.calibrate, §6)."""
    from .joints.registry import joint_type_names
    from .printers import DEFAULT_PRINTER, PROFILES

    k = _command(sub, "calibrate", "a calibration plate to find your printer's clearance d and A_min (§6)")
    k.add_argument("-o", "--output", required=True, metavar="PLATE.stl",
                   help="plate to write: .stl or .3mf (one object per part), in mm")
    k.add_argument("--printer", default=DEFAULT_PRINTER, choices=list(PROFILES),
                   help="profile whose d and A_min the default clearances and radii bracket")
    k.add_argument("--clearances", default=None, metavar="D,D,...",
                   help="clearances d to print, in mm (default: the profile's d × 2/3, 1, 4/3)")
    k.add_argument("--radii", default=None, metavar="R,R,...",
                   help="cylinder radii, in mm (default: those whose ball-and-socket at the profile's d "
                        "has a minimal critical area of A_min × 1/2, 1, 2)")
    k.add_argument("--types", default=None, metavar=",".join(joint_type_names()),
                   help="joint types to print (default: every registered type)")
    k.add_argument("--range", type=float, default=defaults.beta_deg, dest="opening_range",
                   help="opening range β of the ball-and-sockets, in degrees")
    k.add_argument("--voxel", type=float, default=None,
                   help="voxel edge in mm (default: the smallest clearance / 2)")
    k.add_argument("--legend", default=None, metavar="LEGEND.json",
                   help="legend to write (default: PLATE's stem + .legend.json; a .csv is written beside it)")
    k.add_argument("--no-labels", action="store_true", help="leave out the raised label tiles")
    k.add_argument("--quiet", "-q", action="store_true", help="print only errors")
    k.add_argument("--progress", choices=("auto", "always", "never"), default="auto",
                   help="show each specimen on stderr as it is carved (auto: when stderr is a terminal)")


def _cmd_calibrate(args) -> int:
    from .tools.calibrate import build_plate, legend_text, write_plate
    from .printers import get_printer
    from .joints.registry import joint_type_names
    out = Path(args.output)
    if out.suffix.lower() not in OUTPUT_SUFFIXES:
        raise SettingsError(f"--output must end in {' or '.join(OUTPUT_SUFFIXES)}, got '{out.name}'")
    legend = Path(args.legend) if args.legend else None
    if legend is not None and legend.suffix.lower() != ".json":
        raise SettingsError(f"--legend must end in .json, got '{legend.name}'")
    for path in [out] + ([legend] if legend else []):
        if not path.parent.exists() and str(path.parent) not in ("", "."):
            raise SettingsError(f"output folder {path.parent} does not exist")
    types = args.types if args.types else joint_type_names()
    show = {"always": True, "never": False}.get(args.progress, sys.stderr.isatty())
    progress = _Progress(show and not args.quiet)
    plate = build_plate(get_printer(args.printer), clearances=args.clearances, radii=args.radii, types=types,
                        voxel=args.voxel, beta_deg=args.opening_range, labels=not args.no_labels,
                        progress=progress)
    mesh_path, lj, lc = write_plate(plate, out, legend=legend)
    if not args.quiet:
        print(legend_text(plate))
        print(f"wrote     {mesh_path}, {lj}, {lc}")
    return 0


def _version() -> str:
    from . import __version__
    return __version__


class _Progress:
    """Stage-by-stage progress on stderr (a live percentage where a stage reports one)."""

    def __init__(self, enabled: bool):
        self.enabled = enabled
        self.t0 = time.perf_counter()
        self.t = {}
        self.live = False

    def __call__(self, stage: str, fraction: float) -> None:
        if not self.enabled:
            return
        if fraction <= 0:
            self.t[stage] = time.perf_counter()
            print(f"  .. {stage}", file=sys.stderr, flush=True)
        elif fraction >= 1:
            dt = time.perf_counter() - self.t.get(stage, self.t0)
            end = "\r" if self.live else ""
            print(f"{end}  ok {stage} ({dt:.1f} s)".ljust(60 if self.live else 0), file=sys.stderr, flush=True)
            self.live = False
        else:
            self.live = True
            print(f"\r  .. {stage} {100 * fraction:3.0f}%".ljust(60), end="", file=sys.stderr, flush=True)


def _write_vdb(grid, path: Path) -> None:
    from .io.atomic import atomic_path
    from .grid.sparse import import_openvdb

    vdb = import_openvdb("--save-grid")
    g = grid.to_vdb("carved")
    with atomic_path(path, suffix=".vdb") as tmp:
        vdb.write(tmp, grids=[g])


def _cmd_carve(args) -> int:
    from .pipeline import CarveSettings, PrinterSettings, run_carve
    from .mesh.extract import write_mesh

    out = Path(args.output)
    if out.suffix.lower() not in OUTPUT_SUFFIXES and args.format is None:
        raise SettingsError(f"--output must end in {' or '.join(OUTPUT_SUFFIXES)} (or pass --format), "
                            f"got '{out.name}'")
    if not out.parent.exists() and str(out.parent) not in ("", "."):
        raise SettingsError(f"output folder {out.parent} does not exist")
    if args.split_parts and not Path(args.split_parts).is_dir():
        raise SettingsError(f"--split-parts folder {args.split_parts} does not exist")
    report_path = Path(args.report) if args.report else out.with_name(out.stem + ".report.json")
    if not Path(args.input).exists():
        raise SettingsError(f"input file {args.input} does not exist")
    if args.save_grid:
        if Path(args.save_grid).suffix.lower() != ".vdb":
            raise SettingsError(f"--save-grid must end in .vdb, got '{Path(args.save_grid).name}'")
        from .grid.sparse import import_openvdb

        import_openvdb("--save-grid")  # fail before the long work, not after
    from .printers import get_printer

    prof = get_printer(args.printer)
    settings = CarveSettings(
        height=args.height, voxel=args.voxel,
        printer=PrinterSettings(
            clearance=prof.clearance if args.clearance is None else args.clearance,
            min_area=prof.min_area if args.min_area is None else args.min_area,
            bump_radius=prof.bump_radius if args.bump_radius is None else args.bump_radius,
            name=prof.name),
        opening_range_deg=args.opening_range, degeneracy_factor=args.degeneracy_factor,
        seed=args.seed, max_bytes=int(args.max_memory * 2**30), centres=args.centres,
        floating=args.floating, keep_voids=args.keep_voids,
        max_error=args.max_error, max_triangles=args.max_triangles,
        scale_factor=args.scale_factor, ranges_from_animation=args.ranges_from_animation, rig=args.rig)
    if args.joints:
        from .joints.settings import JointSpec, load_joint_settings

        settings.joints_file = str(args.joints)
        joint_file = load_joint_settings(args.joints)
        settings.default_joint, settings.joints = joint_file.resolve(JointSpec(beta_deg=settings.opening_range_deg))
        settings.joint_keys = joint_file.joints
    show = {"always": True, "never": False}.get(args.progress, sys.stderr.isatty())
    progress = _Progress(show and not args.quiet)
    t0 = time.perf_counter()
    _say_compiling(args.quiet)
    result = run_carve(args.input, settings, progress=progress, keep_grid=bool(args.save_grid),
                       warn=lambda w: print(f"sdfjoint: warning: {w}", file=sys.stderr))
    rep = result.report
    rep["seconds"]["total"] = round(time.perf_counter() - t0, 3)
    failed = result.failed
    rep["checks_failed"] = failed
    rep["fixes"] = fixes_for(rep) if failed else []
    if not failed or args.allow_failed_checks:
        fmt = args.format or out.suffix.lower().lstrip(".")
        write_mesh(result.mesh, out, fmt=fmt)
        rep["output"]["file"] = str(out)
        rep["output"]["file_bytes"] = out.stat().st_size
        if args.split_parts:
            files = []
            for k, part in enumerate(result.parts):
                pf = Path(args.split_parts) / f"{out.stem}.part{k:02d}.{fmt}"
                write_mesh(part, pf, fmt=fmt, name=f"{out.stem} part {k}")
                files.append(str(pf))
            rep["output"]["part_files"] = files
        if args.save_grid:
            _write_vdb(result.carved, Path(args.save_grid))
            rep["output"]["grid_file"] = str(args.save_grid)
    write_bytes_atomic(report_path, json.dumps(rep, indent=2, ensure_ascii=False).encode("utf-8"))
    if not args.quiet:
        print(summary(rep, out if (not failed or args.allow_failed_checks) else None, report_path))
    if failed and not args.allow_failed_checks:
        fixes = rep.get("fixes") or []
        hint = f"; {fixes[0]}" if fixes else ""
        print(f"sdfjoint: error: checks failed ({', '.join(failed)}); no mesh written "
              f"(see {report_path}, or pass --allow-failed-checks){hint}", file=sys.stderr)
        return 1
    return 0


def _cmd_kernels(args) -> int:
    from . import kernels

    if args.jobs is not None and args.jobs < 1:
        raise SettingsError(f"--jobs must be >= 1, got {args.jobs}")
    if args.clear:
        print(f"kernels: {kernels.clear_cache()} cached files deleted ({kernels.cache_location()})")
    if args.compile:
        show = sys.stderr.isatty()

        def progress(k, n, t):
            if show or k == n:
                print(f"\r  compiling kernels: {k}/{n} modules, {t:.0f} s", end="" if show else "\n",
                      file=sys.stderr, flush=True)

        n, secs, _ = kernels.compile_all(args.jobs, progress)
        if show:
            print(file=sys.stderr)
        print(f"kernels: {n} compiled or found in the cache in {secs:.0f} s")
    m = kernels.missing()
    print(f"kernels: cached in {kernels.cache_location()}; {m.total - m.kernels} of {m.total} ready"
          + (f", {m.kernels} to compile (about {m.seconds:.0f} s)" if m.kernels else ""))
    return 0


def _say_compiling(quiet: bool) -> None:
    """Say so before a run that must compile kernels (sdfjoint.kernels): how many, about how long."""
    from .kernels import missing

    m = missing()
    if m.kernels and not quiet:
        about = f"at most about {m.seconds:.0f} s: " if m.seconds >= 1 else ""
        print(f"sdfjoint: compiling kernels once ({about}{m.kernels} of {m.total} are not in the cache yet; "
              "'sdfjoint kernels --compile' compiles them all ahead)", file=sys.stderr, flush=True)


def _cmd_inspect(args) -> int:
    from .tools.inspection import format_summary, inspect_mesh, render_segmentation, write_json

    png = Path(args.png) if args.png else Path.cwd() / (Path(args.input).stem + ".segmentation.png")
    if png.suffix.lower() != ".png":
        raise SettingsError(f"--png must end in .png, got '{png.name}'")
    outputs = [png] + ([Path(args.json)] if args.json else [])
    if args.write_joints:
        if Path(args.write_joints).suffix.lower() != ".toml":
            raise SettingsError(f"--write-joints must end in .toml, got '{Path(args.write_joints).name}'")
        outputs.append(Path(args.write_joints))
    for path in outputs:
        if not path.parent.exists() and str(path.parent) not in ("", "."):
            raise SettingsError(f"output folder {path.parent} does not exist")
    mesh, seg, info = inspect_mesh(args.input, height=args.height, degeneracy_factor=args.degeneracy_factor,
                                   seed=args.seed)
    render_segmentation(mesh, seg, png)
    info["png"] = str(png)
    from .tools.inspection import joints_by_height

    info["joints_by_height"] = joints_by_height(mesh, seg, args.height)
    from .rig.presets import carve_preset

    info["rig_preset"] = carve_preset("auto", args.input, mesh).text()  # what `carve --rig auto` would ask
    if args.json:
        write_json(info, args.json)
    print(format_summary(info))
    if args.write_joints:
        from .tools.inspection import write_joint_settings_for

        write_joint_settings_for(mesh, seg, args.write_joints)
    print(f"wrote      {png}" + "".join(f", {x}" for x in (args.json, args.write_joints) if x))
    return 0


def _check_out(path, suffix: str, flag: str) -> Path:
    p = Path(path)
    if p.suffix.lower() != suffix:
        raise SettingsError(f"{flag} must end in {suffix}, got '{p.name}'")
    if not p.parent.exists() and str(p.parent) not in ("", "."):
        raise SettingsError(f"output folder {p.parent} does not exist")
    return p


def _cmd_verify(args) -> int:
    from .checks.files import verify_files

    mesh = Path(args.mesh)
    report = Path(args.report) if args.report else mesh.with_name(mesh.stem + ".report.json")
    js = _check_out(args.json, ".json", "--json") if args.json else None
    if args.report is None and not report.exists() and mesh.is_file():
        return _verify_mesh_only(mesh, js, args.quiet)
    res = verify_files(mesh, report, voxel=args.voxel)
    if js:
        write_bytes_atomic(js, json.dumps(res, indent=2, ensure_ascii=False).encode("utf-8"))
    if not args.quiet:
        f = res["files"]
        ov = res["overall"]
        print(f"sdfjoint verify {mesh} against {report}: voxel {f['voxel_mm']:g} mm, "
              f"{f['shells']} surfaces, {ov['parts']} parts (expected {ov['expected_parts']}), "
              f"{ov.get('voids', 0)} sealed voids" + (f" ({ov['voids_mm3']:.3g} mm³)" if ov.get("voids") else ""))
        print("\n".join(l for l in print_checks_lines(res) if not l.startswith("  error: ")))
        print("time      " + " | ".join(f"{k} {v:.1f} s" for k, v in res.get("seconds", {}).items()))
    return _verify_exit(res, args.quiet)


def _verify_exit(res: dict, quiet: bool) -> int:
    """One ``check failed:`` line per failed check and exit 1, or "all checks passed" and 0."""
    for line in res["failed"]:
        print(f"sdfjoint: check failed: {line}", file=sys.stderr)
    if res["failed"]:
        print(f"sdfjoint: error: {len(res['failed'])} checks failed", file=sys.stderr)
        return 1
    if not quiet:
        print("all checks passed")
    return 0


def _verify_mesh_only(mesh: Path, js: Path | None, quiet: bool) -> int:
    """``sdfjoint verify`` of a mesh with no report beside it: the checks the mesh alone allows."""
    from .checks.files import verify_mesh

    res = verify_mesh(mesh)
    if js:
        write_bytes_atomic(js, json.dumps(res, indent=2, ensure_ascii=False).encode("utf-8"))
    o = res["overall"]
    if not quiet:
        print(f"sdfjoint verify {mesh} (no report beside it: the mesh alone; --report adds the joints' "
              f"checks): {o['shells']} surfaces, {'watertight' if o['watertight'] else 'NOT watertight'}, "
              f"{'manifold' if o['manifold'] else 'NOT manifold'}, {o['voids']} sealed voids"
              + (f" ({o['voids_mm3']:.3g} mm³)" if o["voids"] else ""))
    return _verify_exit(res, quiet)


def _cmd_tune(args) -> int:
    from .printers import get_printer
    from .tools.tune import format_table, parse_dpi, plot, printer_dpi, tune

    png = _check_out(args.output, ".png", "--output")
    js = _check_out(args.json, ".json", "--json") if args.json else None
    if not Path(args.input).exists():
        raise SettingsError(f"input file {args.input} does not exist")
    prof = get_printer(args.printer)
    dpi = parse_dpi(args.dpi) if args.dpi else printer_dpi(args.printer)
    d = prof.clearance if args.clearance is None else args.clearance
    if not (args.budget > 0):
        raise SettingsError(f"--budget must be > 0 s, got {args.budget:g}")
    res = tune(args.input, height=args.height, d=d, dpi=dpi, measure_voxels=args.measure,
               budget_s=args.budget)
    plot(res, png)
    if js:
        write_bytes_atomic(js, json.dumps(res.to_dict(), indent=2).encode("utf-8"))
    print(format_table(res))
    print(f"wrote     {png}" + (f", {js}" if js else ""))
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = _build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    logging.basicConfig(level=logging.DEBUG if args.debug else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    commands = {"carve": _cmd_carve, "inspect": _cmd_inspect, "verify": _cmd_verify, "tune": _cmd_tune,
                "calibrate": _cmd_calibrate, "kernels": _cmd_kernels}
    try:
        return commands[args.command](args)
    except SdfjointError as exc:
        print(f"sdfjoint: error: {error_line(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("sdfjoint: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # a bug: say so in one line unless debugging
        if args.debug:
            raise
        print(f"sdfjoint: internal error: {type(exc).__name__}: {exc} (rerun with --debug for "
              "details, and please report it)", file=sys.stderr)
        return 3
    finally:
        if argv is None:
            # this process is the command and exits on return: the interpreter's exit collects
            # garbage over every object still alive (numba's, scipy's, the run's) several times,
            # which frozen objects are left out of; nothing here needs collecting before the end
            gc.freeze()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
