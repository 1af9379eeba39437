"""The print's checks (§4, §5.2, §6): parts and gaps on the mesh (:mod:`.parts`), range sweep and capture
on the carved grid (:mod:`.motion`), all of them per joint and per part (:mod:`.audit`), and again from
the written files alone (:mod:`.files`, ``sdfjoint verify``)."""
