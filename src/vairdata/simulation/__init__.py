"""Mission simulation on JSBSim: scenarios, guidance, true weather, sensors.

>>> from vairdata.simulation.scenario import load_scenario
>>> from vairdata.simulation.simulate import simulate, write_result
>>> result = simulate(load_scenario("dtft1"), seed=1)   # in memory       # doctest: +SKIP
>>> write_result(result, "run1")                        # contract files  # doctest: +SKIP

See ``docs/simulate.md``.
"""
