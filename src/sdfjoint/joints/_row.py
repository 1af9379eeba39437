"""The hull parameter row: what a joint type writes for the carve kernels (sdfjoint.carving._kernels).

One float64 row per placed joint. The shared fields (centre, axis n, frame
[a, n, f], the zone stack's lattice, r_max, bumps) are written by
:meth:`sdfjoint.carving.hulls.JointHull.params`, each type's own block by its
:meth:`~sdfjoint.joints.registry.Joint.fill_params`; ``KERNEL`` picks the hull
kernel (``registry.KERNEL_*``).
"""

import numba as nb

# fields shared by every joint type
(CX, CY, CZ, NX, NY, NZ, R, RP, H, ALPHA, BETA, D, RCUT, ZLO, ZTOP, RMAX,
 UX, UY, UZ, VX, VY, VZ, A0, B0, Z0, STEP, DZ) = range(27)
#: the hull kernel (registry.KERNEL_BALL, KERNEL_HINGE, KERNEL_SAMPLED, KERNEL_DEEP_HINGE)
KERNEL = 27
#: joint frame [a, n, f] (§5.2 User-Intervention): a = hinge axis, f = theta 0
AX, AY, AZ, FX, FY, FZ = range(28, 34)
#: hinge block (sdfjoint.joints.hinge): slot radius R, hole radius r, pin radius p = r − d,
#: half width b/2, knuckle radius L = R − d, wedge half-angle α, parent top h, swings γf, γb,
#: neck clip radius ρ_n, opening clip radius ρ_o (the deep hinge, sdfjoint.joints.deep_hinge,
#: writes R, r, p, b/2, L, γf, γb)
HINGE0 = 34
(HR, HRI, HPIN, HHB, HL, HALPHA, HH, HGF, HGB, HRN, HRO) = range(HINGE0, HINGE0 + 11)
#: ball-and-socket block (sdfjoint.joints.ball): 1.0 = elliptical range, its semi-axes φa
#: (along a) and φb (along f), min(φa, φb), and the distance (mm) within which the opening's
#: SDF is computed exactly
BALLX0 = 54
BX_ELLIPTIC, BX_PHIA, BX_PHIB, BX_PHIMIN, BX_EXACT = range(BALLX0, BALLX0 + 5)
#: sines and cosines of the ball hull's three cone angles, α + β, α and 90° − β
BX_SAB, BX_CAB, BX_SA, BX_CA, BX_STB, BX_CTB = range(BALLX0 + 5, BALLX0 + 11)
#: beyond this distance from the elliptical opening's surface its SDF is a bound (mm);
#: must exceed the grid's band and the brick test's reach (band + half a brick diagonal)
EXACT_WITHIN = 3.0
#: friction bumps: count, radius r_b, then up to MAX_BUMPS centres (world x, y, z)
NBUMP = 66
RBUMP = 67
BUMP0 = 68
MAX_BUMPS = 16
#: layers of the zone's side-wall stack; a sampled hull's layers follow them in the same array
ZK = BUMP0 + 3 * MAX_BUMPS
NPARAM = ZK + 1


@nb.njit(cache=True)
def frame_coord(prm, x, y, z, e):
    """(p − c) · e for the row's centre c and the unit axis whose x component is field ``e`` (NX, UX, AX, ...)."""
    return (x - prm[CX]) * prm[e] + (y - prm[CY]) * prm[e + 1] + (z - prm[CZ]) * prm[e + 2]
