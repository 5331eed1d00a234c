"""vairdata.io."""
