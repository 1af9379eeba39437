"""The rig (§5.1): rigid links from the skinning weights, the transitions between them with their PCA
planes and the degeneracy filter (:mod:`.segment`), and the joint locations on the scale axis
(:mod:`.locate`); beyond the paper, the bones' anatomical roles read from a humanoid rig's naming and
bone tree (:mod:`.roles`)."""
