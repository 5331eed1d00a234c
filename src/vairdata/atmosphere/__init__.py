"""vairdata.atmosphere."""
