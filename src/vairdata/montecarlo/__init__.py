"""vairdata.montecarlo."""
