"""docs/cli.md, written from the argparse parser that ``rftc`` runs (``rftc.cli.build_parser``).

The page is a golden file: ``tests/test_docs.py`` regenerates it and fails on any
difference, so the reference cannot drift from the parser. Rewrite it with
``python tests/cli_page.py`` (or ``pytest tests/test_docs.py --update-golden``).

Only the parser's own data is used (option strings, metavars, choices, defaults, help and
description texts), never argparse's formatted help, whose wrapping and layout change
between Python versions.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "cli.md"

HEADER = """\
# Command line

<!-- Generated from rftc's argument parser by tests/cli_page.py: do not edit by hand.
     Rewrite it with `python tests/cli_page.py` (or `pytest tests/test_docs.py --update-golden`). -->

This page is generated from the parser `rftc` runs, so it lists exactly the options it
accepts. `rftc COMMAND --help` prints the same. What the commands write and how a folder
given to `-o` is handled: [Output and exit codes](output.md).

"""


def _cell(text: str) -> str:
    return " ".join(text.split()).replace("|", "\\|")


def _metavar(action: argparse.Action) -> str:
    if action.metavar is not None:
        return str(action.metavar)
    if action.choices is not None:
        return "{" + ",".join(map(str, action.choices)) + "}"
    return action.dest.upper()


def _takes_value(action: argparse.Action) -> bool:
    return action.nargs != 0


def _synopsis(prog: str, parser: argparse.ArgumentParser) -> str:
    parts = [prog]
    for action in parser._actions:
        if isinstance(action, argparse._HelpAction):
            continue
        if not action.option_strings:
            parts.append(_metavar(action))
            continue
        flag = action.option_strings[0]
        word = f"{flag} {_metavar(action)}" if _takes_value(action) else flag
        if isinstance(action, argparse._AppendAction):
            word += " …"
        parts.append(word if action.required else f"[{word}]")
    return " ".join(parts)


def _help(action: argparse.Action) -> str:
    text = action.help or ""
    if "%(" in text:
        text = text % {**vars(action), "prog": "rftc"}
    return text


def _rows(parser: argparse.ArgumentParser) -> list[str]:
    rows = ["| argument | value | default | what it does |", "|---|---|---|---|"]
    for action in parser._actions:
        if isinstance(action, argparse._HelpAction):
            continue
        name = ", ".join(f"`{s}`" for s in action.option_strings) or f"`{_metavar(action)}`"
        value = ""
        if action.option_strings and _takes_value(action):
            value = f"`{_metavar(action)}`"
        if action.choices is not None and action.metavar is not None:
            value += " (" + ", ".join(f"`{c}`" for c in action.choices) + ")"
        elif action.choices is not None:
            value = ", ".join(f"`{c}`" for c in action.choices)
        default = ""
        if action.option_strings and _takes_value(action) and action.default not in (None, [], argparse.SUPPRESS):
            default = f"`{action.default}`"
        if action.required and action.option_strings:
            default = "required"
        if isinstance(action, argparse._AppendAction):
            value += " (repeatable)"
        rows.append(f"| {name} | {_cell(value)} | {default} | {_cell(_help(action))} |")
    return rows


def page() -> str:
    from rftc.cli import build_parser

    parser = build_parser()
    out = [HEADER.rstrip("\n"), ""]
    out += [_cell(parser.description or ""), ""]
    if parser.epilog:
        out += [_cell(parser.epilog), ""]
    out += [f"`{_synopsis('rftc', parser).replace(' COMMAND', '')} COMMAND …`", ""]
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    helps = {choice.dest: choice.help for choice in sub._choices_actions}
    out += ["| command | what it does |", "|---|---|"]
    out += [f"| [`rftc {name}`](#rftc-{name}) | {_cell(helps.get(name) or '')} |" for name in sub.choices]
    for name, child in sub.choices.items():
        out += ["", f"## rftc {name}", "", "```", _synopsis(f"rftc {name}", child), "```", ""]
        if child.description:
            out += [_cell(child.description), ""]
        out += _rows(child)
    return "\n".join(out) + "\n"


def main(argv: list[str]) -> int:
    target = Path(argv[0]) if argv else PAGE
    target.write_text(page())
    print(f"wrote {target}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
