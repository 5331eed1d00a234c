"""The command line's entry point: help, exit codes, lazy imports."""

from __future__ import annotations

import subprocess
import sys

import pytest

from vairdata.cli.main import SUBCOMMANDS, main


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "vairdata.cli.main", *args], capture_output=True, text=True, timeout=120
    )


def test_help_lists_commands_and_exits_zero() -> None:
    result = run("--help")
    assert result.returncode == 0, result.stderr
    assert "Usage: vairdata" in result.stdout
    assert "Examples" in result.stdout


def test_unknown_command_and_option_are_bad_input() -> None:
    result = run("no-such-command")
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1 and "Traceback" not in result.stderr
    assert run("--no-such-option").returncode == 2


def test_help_does_not_import_the_heavy_stack() -> None:
    code = (
        "import sys; from vairdata.cli.main import main\n"
        "try:\n    main(['--help'])\nexcept SystemExit:\n    pass\n"
        "mods = ('xarray', 'jsbsim', 'scipy', 'matplotlib', 'dask', 'numba')\n"
        "heavy = [m for m in mods if m in sys.modules]\n"
        "print('HEAVY:' + ','.join(heavy))"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert result.stdout.strip().splitlines()[-1] == "HEAVY:", result.stdout


@pytest.mark.parametrize("name", sorted(SUBCOMMANDS))
def test_every_available_subcommand_has_help(name: str) -> None:
    result = run(name, "--help")
    assert result.returncode == 0, result.stderr
    assert "Usage:" in result.stdout


def test_main_maps_input_errors_to_status_2(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import click

    from vairdata.cli import main as main_module
    from vairdata.errors import InputError

    @click.command()
    def boom() -> None:
        raise InputError("missing variable", "flight.nc", "v_n")

    monkeypatch.setitem(main_module.cli.commands, "boom", boom)
    with pytest.raises(SystemExit) as info:
        main(["boom"])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert err == "vairdata: error: flight.nc: 'v_n': missing variable\n"
