"""vairdata.aero."""
