"""Carving the joints (§5.3, §5.4): joint hulls as implicit CSG cut out of the fabrication grid
(:mod:`.hulls`) and the collision resolution between joints (:mod:`.collisions`)."""
