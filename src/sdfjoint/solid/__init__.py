"""The fabrication solid (§3.1): the fused character as a narrow-band signed distance grid
(:mod:`.fabrication`), its sealed voids filled (:mod:`.voids`), its floating pieces fused, dropped or
kept (:mod:`.floating`), and its scale axis (:mod:`.scale_axis`, §5.1) for joint centres and thin regions."""
