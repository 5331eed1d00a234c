"""Entry point of the ``vairdata`` command.

Subcommands live in their own modules and are imported lazily, so that
``vairdata --help`` stays fast. Exit status per the data contract: 0 success,
2 bad input (one line naming the file and the field), 1 anything else.
"""

from __future__ import annotations

import importlib
import importlib.util
import logging
import sys
import warnings
from typing import Any

import click

# name -> (module, attribute, one-line help shown by ``vairdata --help``)
SUBCOMMANDS: dict[str, tuple[str, str, str]] = {
    "demo": ("vairdata.cli.demo", "demo", "Run the whole job on the bundled dtft1 scenario."),
    "simulate": ("vairdata.cli.simulate", "simulate", "Simulate a mission on JSBSim."),
    "estimate": ("vairdata.cli.estimate", "estimate", "Estimate air data from a flight log."),
    "evaluate": ("vairdata.cli.evaluate", "evaluate", "Compare an estimate with the truth."),
    "report": ("vairdata.cli.report", "report", "Write an HTML report with figures."),
    "adb": ("vairdata.cli.adb", "adb", "Build and check aerodynamic databases."),
    "forecast": ("vairdata.cli.forecast", "forecast", "Inspect and sample forecast files."),
    "montecarlo": ("vairdata.cli.montecarlo", "montecarlo", "Run a Monte Carlo campaign."),
    "tune": ("vairdata.cli.montecarlo", "tune", "Tune the filter's process noise."),
    "forecast-error": (
        "vairdata.cli.forecast_error",
        "forecast_error",
        "Fit the forecast wind-error model.",
    ),
    "bench": ("vairdata.cli.bench", "bench", "Measure the filter's speed."),
    "validate": ("vairdata.cli.validate", "validate", "Check the estimator on unseen flights."),
}


class LazyGroup(click.Group):
    """A click group whose subcommands are imported on first use."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted(set(super().list_commands(ctx)) | set(self._available()))

    @staticmethod
    def _available() -> list[str]:
        names = []
        for name, (module, _attr, _help) in SUBCOMMANDS.items():
            if importlib.util.find_spec(module) is not None:
                names.append(name)
        return names

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        if cmd_name in self.commands:
            return self.commands[cmd_name]
        if cmd_name not in SUBCOMMANDS:
            return None
        module, attr, _ = SUBCOMMANDS[cmd_name]
        if importlib.util.find_spec(module) is None:
            return None
        command = getattr(importlib.import_module(module), attr)
        if not isinstance(command, click.Command):  # pragma: no cover - programming error
            raise TypeError(f"{module}.{attr} is not a click command")
        return command

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        rows = [(name, SUBCOMMANDS[name][2]) for name in self._available()]
        if rows:
            with formatter.section("Commands"):
                formatter.write_dl(rows)


@click.group(cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="vairdata")
@click.option("-q", "--quiet", is_flag=True, help="Only errors.")
@click.option("-v", "--verbose", count=True, help="More detail (repeat for debug output).")
@click.pass_context
def cli(ctx: click.Context, quiet: bool, verbose: int) -> None:
    """Virtual air data: TAS vector, angle of attack, sideslip and Mach without probes.

    \b
    Examples:
      vairdata demo --out demo-run
      vairdata simulate --scenario dtft1 --seed 1 --out run1
      vairdata estimate run1/flight.nc --forecast run1/forecast.grib2 \\
          --vehicle X15 --method ekf --out run1/ekf.nc
      vairdata evaluate run1/ekf.nc --truth run1/truth.nc
    """
    level = logging.ERROR if quiet else (logging.WARNING, logging.INFO, logging.DEBUG)[min(verbose, 2)]
    logging.basicConfig(level=level, format="%(levelname)s: %(message)s")
    # vairdata logs each of its UserWarnings as a WARNING line: the CLI prints it once, not twice
    warnings.filterwarnings("ignore", category=UserWarning, module=r"vairdata(\.|$)")
    ctx.ensure_object(dict)
    ctx.obj["quiet"] = quiet
    ctx.obj["verbose"] = verbose


def _one_line(text: str) -> str:
    """Error text on one line: a newline in a file name is shown as ``\\n``."""
    return "".join(c if c >= " " and c != "\x7f" else repr(c)[1:-1] for c in text)


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread so that every command cleans up as for SIGINT."""


def _terminate(signum: int, frame: object) -> None:
    raise Terminated()


def main(argv: list[str] | None = None) -> Any:
    """Run the command line; map errors to the contract's exit codes."""
    import signal

    try:
        previous = signal.signal(signal.SIGTERM, _terminate)
    except ValueError:  # not the main thread
        previous = None
    try:
        return _main(argv)
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _main(argv: list[str] | None) -> Any:
    from vairdata.errors import VairdataError

    try:
        return cli.main(args=argv, prog_name="vairdata", standalone_mode=False)
    except click.exceptions.Abort as exc:  # click turns KeyboardInterrupt (SIGINT, SIGTERM) into Abort
        what = "terminated" if isinstance(exc.__cause__, Terminated) else "aborted"
        click.echo(f"vairdata: {what}", err=True)
        sys.exit(1)
    except click.exceptions.UsageError as exc:
        # Unknown option, missing argument, bad choice: bad input.
        click.echo(f"vairdata: {_one_line(exc.format_message())}", err=True)
        sys.exit(2)
    except click.exceptions.Exit as exc:
        sys.exit(exc.exit_code)
    except click.exceptions.ClickException as exc:
        click.echo(f"vairdata: {_one_line(exc.format_message())}", err=True)
        sys.exit(exc.exit_code)
    except VairdataError as exc:
        click.echo(f"vairdata: error: {_one_line(str(exc))}", err=True)
        sys.exit(exc.exit_code)
    except KeyboardInterrupt as exc:  # SIGINT, or SIGTERM (Terminated); outputs are atomic
        what = "terminated" if isinstance(exc, Terminated) else "interrupted"
        click.echo(f"vairdata: {what}", err=True)
        sys.exit(1)
    except Exception as exc:  # the last line of defence: one line, status 1
        if logging.getLogger().isEnabledFor(logging.DEBUG):
            raise
        click.echo(
            f"vairdata: internal error: {type(exc).__name__}: {_one_line(str(exc))} "
            "(run with -vv for details)",
            err=True,
        )
        sys.exit(1)


if __name__ == "__main__":  # pragma: no cover
    main()
