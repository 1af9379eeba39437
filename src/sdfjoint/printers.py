"""Printer profiles: the device-dependent settings d, A_min and r_b of §4 and §6.

The paper measured its values on an Objet Connex 500 by printing single-transition
cylinders with hinges and ball-and-sockets over a range of clearances and radii
(§6): parts fused below d = 0.3 mm, joints got brittle below A_min = 10 mm² in
VeroClear / VeroBlack and 3 mm² in the ABS-like digital material, and friction
bumps worked at r_b = 0.7 mm. The other profiles are starting points taken from
service bureaus' design guides for the clearance; their A_min is set by analogy
with the paper's two materials (brittle photopolymers 10 mm², tough nylon 3 mm²)
and must be confirmed with a calibration print on the user's own machine. Every
value can be overridden on the command line.
"""

from __future__ import annotations

from dataclasses import dataclass

from .errors import SettingsError
from .tolerances import defaults


@dataclass(frozen=True)
class PrinterProfile:
    """Clearance d (mm), critical area threshold A_min (mm²), friction bump radius r_b (mm)."""

    name: str
    clearance: float
    min_area: float
    bump_radius: float
    description: str
    source: str


PROFILES: dict[str, PrinterProfile] = {p.name: p for p in (
    PrinterProfile("objet-veroclear", 0.3, 10.0, 0.7, "Objet Connex, VeroClear (the paper's)",
                   "Bächer et al. 2012, §6: measured d, A_min and r_b"),
    PrinterProfile("objet-veroblack", 0.3, 10.0, 0.7, "Objet Connex, VeroBlack (the paper's)",
                   "Bächer et al. 2012, §6: measured d, A_min and r_b"),
    PrinterProfile("objet-abs-like", 0.3, 3.0, 0.7, "Objet Connex, ABS-like digital material",
                   "Bächer et al. 2012, §6: A_min 3 mm² for the ABS-like material"),
    PrinterProfile("fdm", 0.4, 10.0, 0.8, "desktop FDM (PLA/PETG/ABS, 0.4 mm nozzle)",
                   "clearance: Makelab design guidelines (0.4 mm for FDM fits), i.materialise "
                   "assembly clearances (0.3 mm for FDM ABS); A_min by analogy with VeroClear"),
    PrinterProfile("sla", 0.4, 10.0, 0.7, "resin SLA / MSLA (standard resins)",
                   "clearance: Makelab (0.25 mm for SLA fits) to i.materialise (0.6 mm for SLA "
                   "assemblies), 0.4 mm chosen for print-in-place joints that must drain; A_min by "
                   "analogy with the brittle VeroClear"),
    PrinterProfile("sls", 0.6, 3.0, 1.0, "powder bed SLS / MJF (polyamide PA11/PA12)",
                   "clearance: i.materialise assembly clearances (0.6 mm for laser-sintered "
                   "polyamide, so the powder can be removed); A_min by analogy with the tough "
                   "ABS-like material"),
)}

DEFAULT_PRINTER = defaults.printer


def get_printer(name: str) -> PrinterProfile:
    """The profile called ``name``; SettingsError listing the known ones otherwise."""
    try:
        return PROFILES[name]
    except KeyError:
        raise SettingsError(f"unknown --printer '{name}'; known: {', '.join(PROFILES)}") from None
