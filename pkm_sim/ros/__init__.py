"""The simulator node (:mod:`.node`) over :class:`pkm_sim.simulation_loop.SimulationLoop`: its publishers
(:mod:`.outputs`, :mod:`.markers`), its services (:mod:`.services`) and its parameter table (:mod:`.parameters`)."""
