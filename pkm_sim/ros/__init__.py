"""The simulator node (:mod:`.node`) over :class:`pkm_sim.simulation_loop.SimulationLoop`: its publishers
(:mod:`.outputs`, :mod:`.markers`), its services (:mod:`.services`), its parameter table (:mod:`.parameters`)
and the efforts it takes (:mod:`.efforts`)."""
