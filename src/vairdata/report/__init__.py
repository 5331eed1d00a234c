"""vairdata.report."""
