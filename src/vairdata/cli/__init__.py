"""The ``vairdata`` command line (click). Subcommands are imported only when used."""
