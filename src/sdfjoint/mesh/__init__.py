"""The print mesh: marching cubes on the carved grid (:mod:`.extract`), simplification within a bounded
error (:mod:`.simplify`), topology and winding numbers of meshes (:mod:`.topology`, :mod:`.winding`),
closest-point queries (:mod:`.query`) and the STL, 3MF and PLY writers (:mod:`.write`)."""
