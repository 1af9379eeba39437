"""The sparse signed distance grid every stage shares: bricks in a narrow band, tiles elsewhere
(:mod:`.sparse`), and its connected bodies (:mod:`.labels`)."""
