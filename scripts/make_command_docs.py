"""Write docs/commands/<command>.md from each command's ``--help`` (and docs/commands.md).

Run after changing a command's options or help text::

    .venv/bin/python scripts/make_command_docs.py

``tests/unit/test_command_docs.py`` fails when the pages are out of date.
"""

from __future__ import annotations

import sys
from pathlib import Path

import click

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs" / "commands"

EXIT_CODES = (
    "Exit status: 0 success; 2 bad input, with one line naming the file and the field "
    "(no traceback, nothing written); 1 anything else."
)


def _help(command: click.Command, path: list[str]) -> str:
    ctx = click.Context(command, info_name=" ".join(["vairdata", *path]), terminal_width=100)
    return command.get_help(ctx)


def render() -> dict[Path, str]:
    """Pages to write: path -> text."""
    from vairdata.cli.main import SUBCOMMANDS, cli

    ctx = click.Context(cli, info_name="vairdata")
    pages: dict[Path, str] = {}
    index = ["# Commands", "", "One page per command, generated from its `--help`", ""]
    for name in sorted(SUBCOMMANDS):
        command = cli.get_command(ctx, name)
        if command is None:
            continue
        parts = [
            f"# vairdata {name}",
            "",
            SUBCOMMANDS[name][2],
            "",
            "```text",
            _help(command, [name]),
            "```",
            "",
        ]
        if isinstance(command, click.Group):
            for sub_name in sorted(command.commands):
                sub = command.commands[sub_name]
                parts += [
                    f"## vairdata {name} {sub_name}",
                    "",
                    "```text",
                    _help(sub, [name, sub_name]),
                    "```",
                    "",
                ]
        parts += [EXIT_CODES, ""]
        pages[DOCS / f"{name}.md"] = "\n".join(parts)
        index.append(f"- [`vairdata {name}`](commands/{name}.md): {SUBCOMMANDS[name][2]}")
    index += ["", EXIT_CODES, ""]
    pages[ROOT / "docs" / "commands.md"] = "\n".join(index)
    return pages


def main() -> int:
    pages = render()
    if "--check" in sys.argv[1:]:
        stale = [str(p.relative_to(ROOT)) for p, t in pages.items() if not p.is_file() or p.read_text() != t]
        if stale:
            print(f"out of date (run scripts/make_command_docs.py): {stale}")
            return 1
        return 0
    DOCS.mkdir(parents=True, exist_ok=True)
    for path, text in pages.items():
        path.write_text(text)
        print(path.relative_to(ROOT))
    return 0


if __name__ == "__main__":
    sys.exit(main())
