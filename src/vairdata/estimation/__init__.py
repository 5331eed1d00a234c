"""vairdata.estimation."""
