"""The text the CLI prints for a carve and a verify: the summary, the print checks' lines, and the
fix a failed check suggests (options named as the CLI spells them)."""

from __future__ import annotations

from pathlib import Path


def summary(rep: dict, out: Path | None, report_path: Path) -> str:
    """One screen of what the carve found and did."""
    s = rep["settings"]
    inp = rep["input"]
    lines = [f"sdfjoint carve {inp['path']}: height {s['height_mm']:g} mm, voxel {s['voxel_mm']:g} mm, "
             f"d {s['clearance_mm']:g} mm, A_min {s['min_area_mm2']:g} mm², range {s['opening_range_deg']:g}°"]
    lines.append(f"input     {inp.get('vertices_after_weld', '?')} vertices (welded), {inp.get('triangles', '?')} triangles, "
                 f"{len(rep['links'])} links")
    for lo in inp["left_out"]:
        lines.append(f"  left out {lo['name']}: {lo['reason']}")
    js_file = s.get("joint_settings", {}).get("file")
    if js_file:
        lines.append(f"settings  joint settings from {js_file} ({len(s['joint_settings']['joints'])} bones listed, "
                     f"default {s['joint_settings']['defaults']['type']})")
    tr = rep["transitions"]
    kept = [t for t in tr if t["kept"]]
    lines.append(f"transitions {len(tr)} found, {len(kept)} kept, {len(tr) - len(kept)} filtered")
    for t in tr:
        if not t["kept"]:
            lines.append(f"  filtered {t['parent']} -> {t['child']}: {t['reason']}")
    js = rep["joints"]
    acc = [j for j in js if j["accepted"]]
    lines.append(f"joints    {len(acc)} built, {len(js) - len(acc)} rejected")
    rig = rep.get("rig") or {}
    if rig.get("preset"):
        groups = ", ".join(f"{g} {v['built']}/{v['of']}" for g, v in rig["major_joints"].items())
        lines.append(f"  rig preset {rig['preset']}: {rig['major_groups_built']} of {rig['major_groups']} major "
                     f"joints built ({groups})")
    lines += preset_lines(rep)
    col = rep.get("collisions")
    if col and col["groups"]:
        lines.append(f"  collisions (§5.4): {col['groups']} groups, {col['shrinks']} shrink steps, "
                     f"{col['resets']} resets, {col['excluded']} joints excluded")
    if acc:
        lines.append(f"  {'child link':<22} type  {'centre (mm)':<22} r_max  A_min(mm²) bumps parameters (mm, °)")
    for j in acc:
        c = ", ".join(f"{x:.1f}" for x in j["center"])
        par = " ".join(f"{k.replace('_deg', '')} {v:.3g}" for k, v in (j.get("parameters") or {}).items()
                       if v is not None)
        lines.append(f"  {j['child'][:22]:<22} {j['type']:<5} {c:<22} {j['r_max']:5.2f} "
                     f"{j['min_area_mm2']:9.1f} {j.get('bumps', 0):5d} {par}"
                     + (f" (moved {j['offset_mm']:.1f} mm along {j['child']}: the body is too wide at its "
                        "transition)" if j.get("offset_mm") else ""))
    for j in js:
        if not j["accepted"]:
            grow = ""
            if "min_height_mm" in j:
                grow = (f" (designed from {j['min_height_mm']:.0f} mm height)" if j["min_height_mm"]
                        else " (not within 8 times this height)")
            what = "fused" if j.get("type") == "none" else "rejected"
            lines.append(f"  {what} {j['child']}: {j['reason']}{grow}")
    lines += _height_lines(rep, len(acc))
    lines += animation_lines(rep)
    cc = rep.get("contact_cuts", [])
    if cc:
        lines.append(f"contacts  {len(cc)} cut apart by a gap of {cc[0].get('gap_mm', 0):.2f} mm (links that touch, "
                     "neither the other's ancestor: no joint): "
                     + ", ".join(f"{c['links'][0]}/{c['links'][1]}" for c in cc))
    fl = rep.get("floating_pieces", [])
    if fl:
        fs = rep.get("floating", {})
        acts = []
        for a, why in (("fused", f"within d = {fs.get('fuse_gap_mm', 0):g} mm"),
                       ("attached", "by struts"),
                       ("dropped", (f"smaller than {fs.get('min_volume_mm3', 0):.3g} mm³, too small to print"
                                    if fs.get("mode") == "auto" else "")),
                       ("kept", "as parts of their own")):
            n = sum(f["action"] == a for f in fl)
            if n:
                acts.append(f"{n} {a}" + (f" ({why})" if why else ""))
        lines.append(f"floating  {len(fl)} pieces free of the main body: {', '.join(acts)} "
                     f"(--floating {fs.get('mode', 'auto')}; auto|keep|drop|attach)")
    vo = rep.get("voids")
    if vo and vo.get("count"):
        lines.append(f"voids     {vo['count']} sealed cavities, {vo['volume_mm3']:.3g} mm³ in all, "
                     + ("filled (--keep-voids keeps them)" if vo.get("filled") else "kept (--keep-voids)"))
    if rep["output"].get("crumbs_removed"):
        lines.append(f"crumbs    {rep['output']['crumbs_removed']} bodies with no joint too small to print removed "
                     "(chips the cuts broke off, dust)")
    th = rep.get("thin_regions", {})
    if th.get("count"):
        necks = th.get("necks", 0)
        text = (f"thin      {necks} necks and {th['count'] - necks} tips thinner than A_min "
                "(not thickened)")
        if necks:
            w = th["thinnest"][0]
            c = ", ".join(f"{x:.1f}" for x in w["point"])
            text += f"; thinnest neck {w['area_mm2']:.1f} mm² at ({c})"
        lines.append(text)
    sp = rep.get("simplify")
    if sp and sp.get("library") != "none":
        lines.append(f"simplify  {sp['triangles_before']:,} -> {sp['triangles_after']:,} triangles within "
                     f"{sp['max_error_mm']:g} mm (measured: largest {sp['deviation_max_mm']:.4f} mm, mean "
                     f"{sp['deviation_mean_mm']:.4f} mm; --max-error)"
                     + (f", {sp['parts_kept_raw']} parts kept raw" if sp.get("parts_kept_raw") else ""))
    g = rep["grid"]
    lines.append(f"grid      voxel {g['voxel_mm']:g} mm, {g['bricks_carved']} bricks, {g['memory_mb']:.0f} MB "
                 f"(a dense grid would need {g['dense_equivalent_mb']:.0f} MB)")
    o = rep["output"]
    gap = "n/a" if o["min_gap_mm"] is None else f"{o['min_gap_mm']:.3f} mm"
    lines.append(f"output    {o['parts']} parts (expected {o['accepted_joints']} joints + "
                 f"{o.get('printed_bodies', o['fabrication_bodies'])} bodies = {o['expected_parts']}), "
                 f"{o['shells']} surfaces {'all watertight' if o['all_watertight'] else 'NOT watertight'}, smallest gap {gap}, "
                 f"{o['triangles']} triangles")
    lines += print_checks_lines(rep.get("print_checks"))
    if rep.get("checks_failed"):
        lines.append(f"CHECKS FAILED: {', '.join(rep['checks_failed'])}")
        lines += [f"  fix: {f}" for f in rep.get("fixes", [])]
    secs = rep["seconds"]
    lines.append("time      " + " | ".join(f"{k} {v:.1f} s" for k, v in secs.items()
                                           if k != "compile" or v >= 0.05))
    size = rep["output"].get("file_bytes")
    lines.append(f"wrote     {out if out else '(no mesh)'}" + (f" ({size / 2**20:.1f} MB)" if size else "")
                 + f", {report_path}"
                 + (f", {len(rep['output']['part_files'])} part files" if rep["output"].get("part_files") else ""))
    return "\n".join(lines)


def _height_lines(rep: dict, built: int) -> list[str]:
    """``height → joints built`` at a few heights: those built, and the too weak ones designed there."""
    h = (rep.get("settings") or {}).get("height_mm")
    grow = [j["min_height_mm"] for j in rep.get("joints", []) if j.get("min_height_mm")]
    if not h or not grow:
        return []
    heights = sorted({h, 1.25 * h, 1.5 * h, 2 * h} | {g for g in grow if g <= 2 * h})[:6]
    steps = ", ".join(f"{x:.0f} mm → {built + sum(g <= x for g in grow)}" for x in heights)
    return [f"  height → joints built (design only, same cuts): {steps}"]


def preset_lines(rep: dict) -> list[str]:
    """What the rig preset chose (``--rig``), and where a joint was built narrower than asked or not at all."""
    rp = rep.get("rig_preset") or {}
    if not rp.get("mode"):
        return []
    lines = [f"  {rp['text']} (--rig {rp['mode']})"]
    for j in rp.get("joints", []):
        d = j.get("designed") or {}
        built = j.get("built")
        if j.get("withdrawn"):
            lines.append(f"    {j['bone'][:22]:<22} {j['joint']}: {j['withdrawn']}"
                         + ("" if built else f"; not built ({j.get('reason') or 'no kept transition'})"))
        elif j.get("narrowed"):
            lines.append(f"    {j['bone'][:22]:<22} {j['joint']}: {j['narrowed']}"
                         + ("" if built else f"; not built ({j.get('reason') or 'no kept transition'})"))
        elif built is None:
            why = j.get("reason") or "no kept transition"
            lines.append(f"    {j['bone'][:22]:<22} {j['joint']}: not built ({why})")
        elif d.get("note"):
            lines.append(f"    {j['bone'][:22]:<22} {j['joint']}: {d['note']}")
    return lines


def animation_lines(rep: dict) -> list[str]:
    """What the animations gave each joint (``--ranges-from-animation``): type, range, axis and why."""
    an = rep.get("animation")
    if an is None:
        return []
    clips = an["clips"]
    lines = [f"animation {len(clips)} of {an['animations_in_file']} animations read ("
             + (", ".join(f"{c['name']}: {c['samples']} samples, {'/'.join(c['interpolations'])}" for c in clips)
                or "no rotation keys") + "): joint types and ranges from them (--ranges-from-animation)"]
    for j in rep["joints"]:
        a = j.get("animation")
        if a is None:
            continue
        if a["type"] != "ball":
            rng = (f"γf {a['gamma_f_deg']:.1f}° γb {a['gamma_b_deg']:.1f}° (seen {a['gamma_f_seen_deg']:.1f}°, "
                   f"{a['gamma_b_seen_deg']:.1f}°), axis a ({', '.join(f'{x:.2f}' for x in a['axis'])}) "
                   f"{a['axis_tilt_deg']:.0f}° out of ⊥ n")
        else:
            rng = f"β {a['beta_deg']:.1f}° (seen {a['opening_seen_deg']:.1f}°)"
        built = "built" if j["accepted"] else "not built"
        lines.append(f"  {j['child'][:22]:<22} {a['type']:<5} {rng}, {built}: {a['why']}")
        lines += [f"    clamped {c}" for c in a["clamped"]]
        lines += [f"    note: {n}" for n in a["notes"]]
        if a["overridden"]:
            lines.append(f"    the joint settings file sets {', '.join(a['overridden'])} over it")
    return lines


def fixes_for(rep: dict) -> list[str]:
    """For each failed check: what failed (the part or joint) and the one option that would fix it."""
    o = rep["output"]
    pc = rep.get("print_checks") or {}
    po = pc.get("overall", {})
    fixes = []
    if not o["parts_match"]:
        if o["parts"] < o.get("parts_in_grid", o["parts"]):
            fixes.append(f"parts: the mesh joined parts across gaps of about a voxel ({o['parts']} printed, "
                         f"{o.get('parts_in_grid')} in the grid): use a finer --voxel (d/2 or less)")
        else:
            fixes.append(f"parts: {o['parts']} printed, {o['expected_parts']} expected: a cut left a piece "
                         "behind; --floating drop removes loose pieces, a finer --voxel resolves thin cuts")
    for j in pc.get("joints", []):
        if j.get("ok", True):
            continue
        what = ("parts not separate" if not j.get("separate", True) else "gap below d - voxel"
                if not j.get("gap_ok", True) else "range sweep" if not j.get("range_ok", True) else "capture")
        fixes.append(f"joint {j['child']}: {what} failed: set [joints.\"{j['child']}\"] type = \"none\" "
                     "in a --joints file to fuse it (sdfjoint inspect --write-joints writes one)")
    if not o["gap_ok"] and o.get("min_gap_pair"):
        a, b = o["min_gap_pair"]
        fixes.append(f"gap: parts {a} and {b} are {o['min_gap_mm']:.3f} mm apart: use a finer --voxel "
                     f"(d/2 = {rep['settings']['clearance_mm'] / 2:g} mm or less)")
    for t in pc.get("parts", []):
        if not (t.get("watertight", True) and t.get("manifold", True)):
            fixes.append(f"part {t['part']}: not {'watertight' if not t.get('watertight', True) else 'manifold'}: "
                         "use a finer --voxel")
    if not o["inside_input_ok"]:
        fixes.append(f"inside input: the print reaches {o['max_outside_input_mm']:.3f} mm out of the input: "
                     "use a finer --voxel")
    if not po.get("voids_ok", True):
        fixes.append(f"voids: {po.get('voids')} sealed cavities in the print: leave out --keep-voids to fill them")
    return fixes


def print_checks_lines(pc: dict | None) -> list[str]:
    """Summary lines of the print checks (audit.py): one per joint, one per failed check."""
    if not pc:
        return []
    o = pc["overall"]
    js = pc["joints"]
    ok = sum(j["ok"] for j in js)
    lines = [f"checks    {ok}/{len(js)} joints separate, gap >= d - voxel, range sweep and capture passed; "
             f"{o['parts']} parts {'all' if o['watertight'] and o['manifold'] else 'NOT all'} "
             "watertight and manifold"]
    for j in js:
        m = j.get("motion", {})
        gap = f"{j['gap_mm']:.3f} mm" if j.get("gap_mm") is not None else "n/a"
        rng = "ok" if j["range_ok"] else "FAILED"
        if isinstance(m.get("worst_inside_overlap"), (int, float)):
            rng += f" (overlap {m['worst_inside_overlap']:.2f} vox in range"
            rng += (f", {m['least_beyond_overlap']:.2f} beyond)"
                    if isinstance(m.get("least_beyond_overlap"), (int, float)) else ")")
        cap = "ok" if j["capture_ok"] else "FAILED"
        if isinstance(m.get("least_capture_overlap"), (int, float)):
            cap += f" (overlap {m['least_capture_overlap']:.2f} vox when pulled)"
        lines.append(f"  {j['child'][:22]:<22} {'ok    ' if j['ok'] else 'FAILED'} gap {gap}, "
                     f"range {rng}, capture {cap}")
    lines += [f"  error: {f}" for f in pc.get("failed", [])]
    return lines
