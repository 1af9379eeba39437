"""The tolerances and defaults every stage shares (in the manner of trimesh's ``tol``).

``tol`` holds the rules that turn the printer's clearance d (§6) and the
grid's voxel into the numbers the checks and searches use; ``defaults`` the
settings the CLI, the joint settings and the library start from. Both are
frozen: a stage reads them, none changes them.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Tolerances:
    """How close to d a print may come, and how far the searches for it look (mm, voxels)."""

    #: gaps between moving parts may come out narrower than d by this many voxels (§4, §6)
    gap_voxels: float = 1.0
    #: the part-gap searches look this many voxels past d
    window_voxels: float = 2.0
    #: a moved child may reach this many voxels into its parent within its range (checks.motion)
    motion_voxels: float = 1.0
    #: pulled past its play, the child must reach at least this many voxels into its parent
    capture_voxels: float = 0.25

    def min_gap(self, d: float, voxel: float) -> float:
        """The smallest gap (mm) a print passes with: ``d - voxel``."""
        return d - self.gap_voxels * voxel

    def gap_window(self, d: float, voxel: float) -> float:
        """How far (mm) the gap searches look for a pair of parts: ``d + 2 voxel``."""
        return d + self.window_voxels * voxel


@dataclass(frozen=True)
class Defaults:
    """The settings a carve starts from (mm, degrees).

    :class:`sdfjoint.pipeline.CarveSettings`, the CLI's options and the joint
    settings' ``[defaults]`` table take their values from here.
    """

    height: float = 150.0
    voxel: float = 0.15
    #: the opening range β of the paper's "default joints" (§5.2)
    beta_deg: float = 5.0
    #: a hinge's forward and backward swings γf, γb
    gamma_deg: float = 45.0
    #: f of §5.1's degeneracy filter
    degeneracy_factor: float = 3.75
    #: s of the scale axis transform (Miklos et al. 2010)
    scale_factor: float = 1.1
    #: the narrow band's half-width, in voxels
    band_voxels: float = 3.0
    #: grids larger than this are refused (GB)
    max_memory_gb: float = 8.0
    #: the printer profile (sdfjoint.printers) whose d, A_min and r_b a carve uses
    printer: str = "objet-veroclear"


tol = Tolerances()
defaults = Defaults()
