"""The commands around a carve: ``inspect`` (:mod:`.inspection`), ``tune`` the voxel against a printer's
DPI (:mod:`.tune`) and ``calibrate`` a printer's d and A_min with a test plate (:mod:`.calibrate`, §6)."""
