"""numba kernels for the hinges' joint hulls (private; geometry in sdfjoint.joints.hinge and
sdfjoint.joints.deep_hinge, §5.2–5.3).

The hinge's fields live in the parameter row's HINGE0 block (offsets below);
the shared fields (centre, n, frame a/f, D, zone stack, ZLO/ZTOP) are the row's
(:mod:`sdfjoint.joints._row`). With signed distances (negative inside) and local
coordinates x = q·a, y = q·f, z = q·n, ρ = sqrt(y² + z²), φ = atan2(y, z):

* parent keeps  PK = ({z <= h} \\ (S ∪ O)) ∪ {ρ <= p}
* child keeps   CK = ({|x| <= b/2 − d} ∩ {ρ >= r} ∩ ({ρ <= L} ∪ N)) ∪ T
* hull          H  = Z \\ (PK ∪ CK),  sdf_H = max(sdf_Z, −sdf_PK, −sdf_CK)

The deep hinge (cut-away clevis) reads the same block (R, r, p, b/2, L, γf, γb)
with its own parts, C' and P' its eroded child and parent sectors:

* parent keeps  PK = (P' \\ S) ∪ {ρ <= p} ∪ ({|x| >= b/2} ∩ {ρ <= L})
* child keeps   CK = (C' ∩ {ρ >= R}) ∪ ({|x| <= b/2 − d} ∩ {ρ >= r} ∩ ({ρ <= L} ∪ C'))
"""

from __future__ import annotations

import math

import numba as nb

from ..joints._row import (AX, D, FX, HALPHA, HGB, HGF, HH, HHB, HL, HPIN, HR, HRI, HRN, HRO, NX, UX, VX, ZLO, ZTOP,
                          frame_coord)
from ._zone_kernels import zone_lookup


@nb.njit(cache=True, inline="always")
def _ray_distance(y, z, t):
    """Distance from (y, z) to the ray from 0 at angle t (from +z towards +y)."""
    st = math.sin(t)
    ct = math.cos(t)
    if y * st + z * ct >= 0.0:
        return abs(y * ct - z * st)
    return math.sqrt(y * y + z * z)


@nb.njit(cache=True, inline="always")
def sector_sdf(y, z, t1, t2):
    """Exact 2D signed distance to the sector t1 <= φ <= t2 (−π < t1 < t2 < π), apex at 0."""
    phi = math.atan2(y, z)
    dd = min(_ray_distance(y, z, t1), _ray_distance(y, z, t2))
    if t1 <= phi <= t2:
        return -dd
    return dd


@nb.njit(cache=True)
def hinge_hull_sdf_point(prm, zone, x, y, z):
    """Signed distance to the removed volume (the joint hull) of a hinge; negative inside."""
    zz = frame_coord(prm, x, y, z, NX)
    xa = frame_coord(prm, x, y, z, AX)
    yf = frame_coord(prm, x, y, z, FX)
    rho = math.sqrt(yf * yf + zz * zz)
    ax = abs(xa)
    d = prm[D]
    hb = prm[HHB]
    alpha = prm[HALPHA]
    gf = prm[HGF]
    gb = prm[HGB]
    # parent keeps {z <= h} minus slot S and opening O, plus the pin
    slot = max(ax - hb, rho - prm[HR])
    opening = max(max(ax - hb, rho - prm[HRO]), sector_sdf(yf, zz, -(alpha + gb), alpha + gf))
    pk = max(zz - prm[HH], -min(slot, opening))
    pk = min(pk, rho - prm[HPIN])
    # child keeps the knuckle and the eroded, clipped neck in its strip, plus T
    neck = max(sector_sdf(yf, zz, -alpha, alpha) + d, rho - prm[HRN])
    ck = max(max(ax - (hb - d), prm[HRI] - rho), min(rho - prm[HL], neck))
    hd = prm[HH] + d
    tf = hd - (zz * math.cos(gf) - yf * math.sin(gf))
    tb = hd - (zz * math.cos(gb) + yf * math.sin(gb))
    ck = min(ck, max(tf, tb))
    a = frame_coord(prm, x, y, z, UX)
    b = frame_coord(prm, x, y, z, VX)
    side = zone_lookup(prm, zone, a, b, zz, 0)
    zn = max(side, max(prm[ZLO] - zz, zz - prm[ZTOP]))
    return max(zn, max(-pk, -ck))


@nb.njit(cache=True)
def deep_hinge_hull_sdf_point(prm, zone, x, y, z):
    """Signed distance to the removed volume of a deep hinge (module docstring); negative inside."""
    zz = frame_coord(prm, x, y, z, NX)
    ax = abs(frame_coord(prm, x, y, z, AX))
    yf = frame_coord(prm, x, y, z, FX)
    rho = math.sqrt(yf * yf + zz * zz)
    d = prm[D]
    hb = prm[HHB]
    t_f = 0.5 * math.pi - 0.5 * prm[HGF]
    t_b = -(0.5 * math.pi - 0.5 * prm[HGB])
    child_sector = sector_sdf(yf, zz, t_b, t_f) + 0.5 * d
    parent_sector = sector_sdf(yf, -zz, t_b, t_f) + 0.5 * d
    slot = max(ax - hb, rho - prm[HR])
    ends = max(hb - ax, rho - prm[HL])
    pk = min(min(max(parent_sector, -slot), rho - prm[HPIN]), ends)
    knuckle = max(max(ax - (hb - d), prm[HRI] - rho), min(rho - prm[HL], child_sector))
    ck = min(max(child_sector, prm[HR] - rho), knuckle)
    a = frame_coord(prm, x, y, z, UX)
    b = frame_coord(prm, x, y, z, VX)
    side = zone_lookup(prm, zone, a, b, zz, 0)
    zn = max(side, max(prm[ZLO] - zz, zz - prm[ZTOP]))
    return max(zn, max(-pk, -ck))
