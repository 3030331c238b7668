"""Write docs/cli.md, the command-line reference, from the parser itself (``sgbench.cli.build_parser``).

    .venv/bin/python scripts/cli_reference.py           # rewrite docs/cli.md
    .venv/bin/python scripts/cli_reference.py --check   # exit 1 where docs/cli.md differs from a fresh one

The page is each command's ``--help`` as argparse prints it, at a fixed width (so it does not
depend on the terminal); tests/test_docs.py checks that the committed page equals a fresh one.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "cli.md"
WIDTH = 100
"""Columns of the help text (argparse reads them from ``COLUMNS``)."""

INTRO = """# Command line

Every command and option of `sgbench`, as `sgbench COMMAND --help` prints it. This page is
generated from the parser (`python scripts/cli_reference.py`); a test checks that it matches, so
it cannot drift. Bad input is one line and exit code 2; `--plugin FILE_OR_MODULE` (or
`SGBENCH_PLUGINS`) reaches every command.
"""


def _subcommands(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return {}


def render() -> str:
    """The page's Markdown."""
    old = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = str(WIDTH)
    try:
        from sgbench.cli import build_parser

        parser = build_parser()
        parts = [INTRO, "## sgbench\n", "```text\n" + parser.format_help().rstrip() + "\n```\n"]
        commands = _subcommands(parser)
        parts.append("| command | what |\n|---|---|\n" + "".join(
            f"| [`{name}`](#sgbench-{name}) | {(sub.description or '').rstrip('.')} |\n" for name, sub in commands.items()))
        for name, sub in commands.items():
            parts.append(f"## sgbench {name}\n")
            parts.append("```text\n" + sub.format_help().rstrip() + "\n```\n")
            for inner_name, inner in _subcommands(sub).items():
                parts.append(f"### sgbench {name} {inner_name}\n")
                parts.append("```text\n" + inner.format_help().rstrip() + "\n```\n")
    finally:
        if old is None:
            os.environ.pop("COLUMNS", None)
        else:
            os.environ["COLUMNS"] = old
    return "\n".join(parts)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    text = render()
    if argv == ["--check"]:
        if not PAGE.exists() or PAGE.read_text() != text:
            print(f"{PAGE.relative_to(ROOT)} is not the parser's: run python scripts/cli_reference.py", file=sys.stderr)
            return 1
        return 0
    if argv:
        print("usage: python scripts/cli_reference.py [--check]", file=sys.stderr)
        return 2
    PAGE.write_text(text)
    print(f"wrote {PAGE.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
