"""The one grid type: a sparse, bricked signed distance grid (millimetres).

Memory grows with the surface, not the bounding box: only bricks of
``BRICK**3`` voxels near a surface hold values; every other brick is a *tile*
that stores just its sign (-1 inside, +1 outside) and reads as ``tile * band``.
This is the layout of OpenVDB's leaf nodes and inside/outside tiles, kept in
plain numpy arrays so that numba kernels can work on it directly.

Conventions (everywhere in sdfjoint):

* values are signed distances in mm, **negative inside**, clamped to
  ``[-band, band]``;
* voxel ``(i, j, k)`` has its centre at ``origin + voxel * (i, j, k)``;
* brick ``(a, b, c)`` holds voxels ``a*BRICK .. a*BRICK + BRICK - 1`` etc.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import _kernels as _k
from ..errors import MissingDependencyError, SettingsError

BRICK = _k.B


@dataclass
class SparseGrid:
    """Signed distance values on bricks near the surface, sign-only tiles elsewhere.

    Attributes
    ----------
    voxel : float
        Voxel edge in mm.
    origin : (3,) float64 ndarray
        World position (mm) of the centre of voxel (0, 0, 0).
    band : float
        Half-width of the narrow band in mm; stored values lie in [-band, band].
    index : (NA, NB, NC) int32 ndarray
        Slot of each brick in ``bricks``, or -1 for a tile.
    tile : (NA, NB, NC) int8 ndarray
        Sign of each tile: -1 inside, +1 outside (ignored where a brick exists).
    bricks : (K, BRICK, BRICK, BRICK) float32 ndarray
        Values of the allocated bricks.
    coords : (K, 3) int32 ndarray
        Brick coordinates of each slot.

    ``bricks`` may be the first K slots of a larger, mostly untouched buffer
    (:meth:`reserve`): new bricks then take the spare slots instead of copying
    the pool (the untouched pages of ``np.empty`` cost no memory).
    """

    voxel: float
    origin: np.ndarray
    band: float
    index: np.ndarray
    tile: np.ndarray
    bricks: np.ndarray
    coords: np.ndarray
    _buf: np.ndarray | None = field(default=None, repr=False, compare=False)

    # ------------------------------------------------------------------ build
    @classmethod
    def empty(cls, lo: np.ndarray, hi: np.ndarray, voxel: float, band: float) -> "SparseGrid":
        """A grid covering the box ``[lo, hi]`` (mm), all tiles outside, no bricks."""
        if not voxel > 0:
            raise SettingsError(f"voxel must be > 0 mm, got {voxel}")
        lo = np.asarray(lo, dtype=np.float64)
        hi = np.asarray(hi, dtype=np.float64)
        nvox = np.ceil((hi - lo) / voxel).astype(np.int64) + 1
        nbr = (nvox + BRICK - 1) // BRICK
        return cls(
            voxel=float(voxel),
            origin=lo.copy(),
            band=float(band),
            index=np.full(tuple(nbr), -1, dtype=np.int32),
            tile=np.ones(tuple(nbr), dtype=np.int8),
            bricks=np.zeros((0, BRICK, BRICK, BRICK), dtype=np.float32),
            coords=np.zeros((0, 3), dtype=np.int32),
        )

    @classmethod
    def from_dense(cls, values: np.ndarray, origin, voxel: float, band: float) -> "SparseGrid":
        """A sparse grid from a dense array of signed distances (tests, small analytic shapes).

        Bricks whose values all lie beyond the band become tiles of that sign.
        """
        v = np.asarray(values, dtype=np.float32)
        nbr = [(s + BRICK - 1) // BRICK for s in v.shape]
        pad = [(0, n * BRICK - s) for n, s in zip(nbr, v.shape)]
        v = np.pad(v, pad, mode="edge")
        v = np.clip(v, -band, band)
        blocks = v.reshape(nbr[0], BRICK, nbr[1], BRICK, nbr[2], BRICK).transpose(0, 2, 4, 1, 3, 5)
        vmin = blocks.min(axis=(3, 4, 5))
        vmax = blocks.max(axis=(3, 4, 5))
        g = cls(float(voxel), np.asarray(origin, dtype=np.float64).copy(), float(band),
                np.full(tuple(nbr), -1, dtype=np.int32), np.where(vmax < 0, -1, 1).astype(np.int8),
                np.zeros((0, BRICK, BRICK, BRICK), np.float32), np.zeros((0, 3), np.int32))
        keep = ~((vmin >= band) | (vmax <= -band))
        bc = np.argwhere(keep).astype(np.int32)
        g.coords = bc
        g.bricks = np.ascontiguousarray(blocks[bc[:, 0], bc[:, 1], bc[:, 2]])
        g.index[bc[:, 0], bc[:, 1], bc[:, 2]] = np.arange(len(bc), dtype=np.int32)
        return g

    # ------------------------------------------------------------ properties
    @property
    def shape(self) -> tuple[int, int, int]:
        """Voxel dimensions of the lattice the grid covers."""
        return tuple(int(n) * BRICK for n in self.index.shape)  # type: ignore[return-value]

    @property
    def n_bricks(self) -> int:
        return int(self.bricks.shape[0])

    @property
    def nbytes(self) -> int:
        """Bytes held by the grid's arrays."""
        return int(self.index.nbytes + self.tile.nbytes + self.bricks.nbytes + self.coords.nbytes)

    def dense_nbytes(self) -> int:
        """Bytes a dense float32 array over the same lattice would need (for reports)."""
        return int(np.prod(self.shape, dtype=np.int64) * 4)

    def brick_lo_world(self) -> np.ndarray:
        """World position (mm) of the first voxel centre of every allocated brick, (K, 3)."""
        return self.origin + self.voxel * (self.coords.astype(np.float64) * BRICK)

    # ------------------------------------------------------------ allocation
    def unique_bricks(self, bc: np.ndarray) -> np.ndarray:
        """The distinct brick coordinates of ``bc`` (k, 3), in lattice order (one 1-D sort)."""
        bc = np.asarray(bc, dtype=np.int64).reshape(-1, 3)
        if len(bc) == 0:
            return bc
        n0, n1, n2 = self.index.shape
        key = np.unique((bc[:, 0] * n1 + bc[:, 1]) * n2 + bc[:, 2])
        return np.stack([key // (n1 * n2), (key // n2) % n1, key % n2], axis=1)

    def _spare(self) -> int:
        """Slots free after ``bricks`` in its buffer (0 unless ``bricks`` is its prefix)."""
        b = self._buf
        if b is None:
            return 0
        if self.n_bricks and (self.bricks.ctypes.data != b.ctypes.data
                              or not self.bricks.flags.c_contiguous):
            return 0
        return len(b) - self.n_bricks

    def reserve(self, extra: int) -> None:
        """Make room for ``extra`` more bricks without a copy per later allocation.

        Grows the buffer by at least a quarter when it must grow (one copy of
        the pool), so repeated allocations cost amortised O(1) each.
        """
        K = self.n_bricks
        if self._spare() >= extra:
            return
        cap = max(K + int(extra), int(1.25 * K) + 64)
        buf = np.empty((cap,) + (BRICK, BRICK, BRICK), dtype=np.float32)
        buf[:K] = self.bricks
        self._buf = buf
        self.bricks = buf[:K]

    def new_bricks(self, n: int, spare: float = 0.5) -> np.ndarray:
        """An uninitialised pool of ``n`` bricks and ``spare * n`` free slots; ``bricks`` set to it.

        (A carve allocates new bricks around its joints; free slots cost
        address space only.)
        """
        self._buf = np.empty((int((1.0 + spare) * n) + 64, BRICK, BRICK, BRICK), dtype=np.float32)
        self.bricks = self._buf[:n]
        return self.bricks

    def activate(self, brick_coords: np.ndarray) -> np.ndarray:
        """Allocate bricks at the given coarse coordinates (those not yet allocated).

        New bricks are filled with their tile's value (``tile * band``).
        Returns the slots of all requested bricks, in input order.
        """
        bc = np.asarray(brick_coords, dtype=np.int64).reshape(-1, 3)
        if bc.size == 0:
            return np.zeros(0, dtype=np.int64)
        nbr = np.array(self.index.shape)
        if (bc < 0).any() or (bc >= nbr).any():
            raise ValueError("brick coordinates outside the grid")
        slots = self.index[bc[:, 0], bc[:, 1], bc[:, 2]]
        new = self.unique_bricks(bc[slots < 0])
        if len(new):
            k0 = self.n_bricks
            fill = (self.tile[new[:, 0], new[:, 1], new[:, 2]].astype(np.float32) * np.float32(self.band))
            self.reserve(len(new))
            self.bricks = self._buf[:k0 + len(new)]
            self.bricks[k0:] = fill[:, None, None, None]
            self.coords = np.concatenate([self.coords, new.astype(np.int32)], axis=0)
            self.index[new[:, 0], new[:, 1], new[:, 2]] = np.arange(k0, k0 + len(new), dtype=np.int32)
        return self.index[bc[:, 0], bc[:, 1], bc[:, 2]].astype(np.int64)

    def compact(self) -> int:
        """Turn bricks whose voxels all read ±band into tiles of that sign; returns how many."""
        if self.n_bricks == 0:
            return 0
        out_all = np.empty(self.n_bricks, dtype=np.bool_)
        in_all = np.empty(self.n_bricks, dtype=np.bool_)
        _k.uniform_bricks(self.bricks, np.float32(self.band), out_all, in_all)
        drop = out_all | in_all
        if not drop.any():
            return 0
        c = self.coords
        self.tile[c[out_all, 0], c[out_all, 1], c[out_all, 2]] = 1
        self.tile[c[in_all, 0], c[in_all, 1], c[in_all, 2]] = -1
        self.index[c[drop, 0], c[drop, 1], c[drop, 2]] = -1
        # in place (no second pool): the kept bricks move to the front
        self.coords = np.ascontiguousarray(self.coords)
        w = int(_k.move_kept(self.bricks, self.coords, ~drop))
        self.bricks = self.bricks[:w]
        self.coords = self.coords[:w]
        self.index[self.coords[:, 0], self.coords[:, 1], self.coords[:, 2]] = np.arange(
            len(self.coords), dtype=np.int32)
        return int(drop.sum())

    def copy_with(self, brick_coords: np.ndarray) -> "SparseGrid":
        """A copy of the grid with bricks also allocated at ``brick_coords`` (one copy of the pool)."""
        bc = np.asarray(brick_coords, dtype=np.int64).reshape(-1, 3)
        new = self.unique_bricks(bc[self.index[bc[:, 0], bc[:, 1], bc[:, 2]] < 0]) if len(bc) else bc
        K = self.n_bricks
        bricks = np.empty((K + len(new), BRICK, BRICK, BRICK), dtype=np.float32)
        bricks[:K] = self.bricks
        if len(new):
            fill = self.tile[new[:, 0], new[:, 1], new[:, 2]].astype(np.float32) * np.float32(self.band)
            bricks[K:] = fill[:, None, None, None]
        index = self.index.copy()
        index[new[:, 0], new[:, 1], new[:, 2]] = np.arange(K, K + len(new), dtype=np.int32)
        coords = np.concatenate([self.coords, new.astype(np.int32)], axis=0)
        return SparseGrid(self.voxel, self.origin.copy(), self.band, index, self.tile.copy(), bricks, coords)

    def copy(self) -> "SparseGrid":
        return SparseGrid(
            self.voxel, self.origin.copy(), self.band, self.index.copy(), self.tile.copy(),
            self.bricks.copy(), self.coords.copy(),
        )

    # --------------------------------------------------------------- queries
    def sample(self, points: np.ndarray) -> np.ndarray:
        """Trilinearly interpolated signed distance (mm) at world points (N, 3)."""
        pts = np.ascontiguousarray(np.asarray(points, dtype=np.float64).reshape(-1, 3))
        out = np.empty(len(pts), dtype=np.float64)
        _k.sample_trilinear(self.index, self.tile, self.bricks, np.float32(self.band),
                            self.origin, self.voxel, pts, out)
        return out

    def dense(self, lo: tuple[int, int, int], shape: tuple[int, int, int]) -> np.ndarray:
        """Voxels ``lo .. lo + shape`` as a dense float32 array (tiles filled in)."""
        out = np.empty(tuple(int(s) for s in shape), dtype=np.float32)
        _k.fill_dense(self.index, self.tile, self.bricks, np.float32(self.band),
                      np.asarray(lo, dtype=np.int64), out)
        return out

    def max_of_at_surface(self, other: "SparseGrid", slots: np.ndarray | None = None) -> float:
        """Largest value of ``other`` on this grid's zero level set (at its edge crossings).

        With ``other`` the fabrication grid F and ``self`` the carved grid, this
        says how far the print's surface sticks out of the input (mm): the
        vertices marching cubes will place are exactly these crossings.
        ``slots``: only the crossings of these bricks (and their edges into
        neighbouring tiles); None: all bricks.
        """
        if self.voxel != other.voxel:
            raise ValueError(f"grids differ in voxel size ({self.voxel} vs {other.voxel} mm); resample first")
        shift = np.round((self.origin - other.origin) / self.voxel).astype(np.int64)
        if not np.allclose(other.origin + shift * self.voxel, self.origin):
            raise ValueError("grids are not on the same lattice; resample first")
        slots = (np.arange(self.n_bricks, dtype=np.int64) if slots is None
                 else np.asarray(slots, dtype=np.int64))
        if len(slots) == 0:
            return float("-inf")
        out = np.empty(len(slots))
        # coords in C order: one compiled kernel for every grid
        _k.max_at_crossings(self.index, self.tile, self.bricks, np.float32(self.band),
                            self.coords.astype(np.int64, order="C"), slots, other.index, other.tile,
                            other.bricks, np.float32(other.band), shift, out)
        return float(out.max())

    def world_to_voxel(self, points: np.ndarray) -> np.ndarray:
        """Continuous voxel coordinates of world points."""
        return (np.asarray(points, dtype=np.float64) - self.origin) / self.voxel

    def voxel_to_world(self, ijk: np.ndarray) -> np.ndarray:
        return self.origin + self.voxel * np.asarray(ijk, dtype=np.float64)

    def slice(self, axis: int, world: float) -> tuple[np.ndarray, tuple[float, float, float, float]]:
        """A 2D slice through the grid at world coordinate ``world`` along ``axis``.

        Returns the values and the extent ``(u0, u1, v0, v1)`` in mm of the other
        two axes (in increasing axis order), for ``matplotlib.imshow``.
        """
        n = self.shape
        idx = int(round((world - self.origin[axis]) / self.voxel))
        idx = min(max(idx, 0), n[axis] - 1)
        lo = [0, 0, 0]
        shp = list(n)
        lo[axis] = idx
        shp[axis] = 1
        vals = self.dense(tuple(lo), tuple(shp)).squeeze(axis)
        others = [a for a in range(3) if a != axis]
        ext = []
        for a in others:
            ext += [self.origin[a], self.origin[a] + self.voxel * (n[a] - 1)]
        return vals, tuple(ext)  # type: ignore[return-value]

    # ----------------------------------------------------------------- VDB
    def to_vdb(self, name: str = "sdf"):
        """Copy into an OpenVDB ``FloatGrid`` level set (needs pyopenvdb/openvdb)."""
        vdb = import_openvdb("writing .vdb grids")
        g = vdb.FloatGrid(background=float(self.band))
        g.name = name
        g.gridClass = vdb.GridClass.LEVEL_SET
        g.transform = vdb.createLinearTransform(voxelSize=self.voxel)
        # The voxel (0,0,0) centre sits at origin: shift index space accordingly.
        shift = np.round(self.origin / self.voxel).astype(np.int64)
        # Tiles inside: write their sign as inactive tiles so the level set keeps its inside.
        for a, b, c in np.argwhere((self.index < 0) & (self.tile < 0)):
            ijk0 = (np.array([a, b, c]) * BRICK + shift).tolist()
            ijk1 = (np.array(ijk0) + BRICK - 1).tolist()
            g.fill(tuple(ijk0), tuple(ijk1), -float(self.band), active=False)
        for s, (a, b, c) in enumerate(self.coords):
            lo = np.array([a, b, c], dtype=np.int64) * BRICK + shift
            g.copyFromArray(np.ascontiguousarray(self.bricks[s]), ijk=tuple(int(x) for x in lo))
        return g


def import_openvdb(feature: str):
    """Import OpenVDB's Python binding (``openvdb`` >= 11, else ``pyopenvdb``).

    Raises :class:`MissingDependencyError` naming the feature and how to install it.
    """
    try:
        import openvdb as vdb  # OpenVDB >= 11
        return vdb
    except ImportError:
        pass
    try:
        import pyopenvdb as vdb
        return vdb
    except ImportError as exc:
        raise MissingDependencyError(
            f"{feature} needs OpenVDB's Python binding, which is not importable here "
            f"({exc}); on Debian: `apt-get install python3-openvdb` and use a virtual "
            "environment made with `--system-site-packages` and numpy<2"
        ) from None
