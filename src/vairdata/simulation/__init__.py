"""vairdata.simulation."""
