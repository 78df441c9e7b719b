"""``egocomp --help`` is for people: plain text, one line a command, an example of each, and the
lab's commands registered by the lab itself."""

from __future__ import annotations

import argparse
import re
import shlex
import subprocess
import sys

import pytest
from egocomp import cli

# Sphinx roles (:mod:`x`, :func:`~x.y`) and reST literals.
MARKUP = re.compile(r":[a-z]+:`|``")
COMMANDS = ("stabilize", "batch", "plot", "quality", "recognize-train", "recognize-demo", "demo", "evaluate", "bench")


def _commands(parser: argparse.ArgumentParser) -> cli.Commands:
    return next(a for a in parser._actions if isinstance(a, cli.Commands))


def _help(argv: list[str], capsys, monkeypatch) -> str:
    monkeypatch.setenv("COLUMNS", "80")
    with pytest.raises(SystemExit) as exc:
        cli.main([*argv, "--help"])
    assert exc.value.code == 0
    return capsys.readouterr().out


def test_every_command_is_registered():
    assert set(_commands(cli.parser()).choices) == set(COMMANDS)


@pytest.mark.parametrize("command", [[], *([c] for c in COMMANDS)], ids=["egocomp", *COMMANDS])
def test_the_help_is_plain_text(command, capsys, monkeypatch):
    text = _help(command, capsys, monkeypatch)
    assert not MARKUP.search(text), MARKUP.search(text)


def test_every_command_is_listed_on_one_line(capsys, monkeypatch):
    text = _help([], capsys, monkeypatch)
    listing = text.split("\ncommands:\n", 1)[1].split("\n\n", 1)[0].splitlines()[1:]  # after {a,b,...}
    assert [line.split()[0] for line in listing] == list(COMMANDS), listing
    for line in listing:
        assert re.fullmatch(r"    \S+ {2,}\S.*", line), line


@pytest.mark.parametrize("command", COMMANDS)
def test_every_command_opens_its_help_with_a_description(command, capsys, monkeypatch):
    text = _help([command], capsys, monkeypatch)
    usage, description = text.split("\n\n")[:2]
    assert usage.startswith(f"usage: egocomp {command}")
    assert not description.startswith(("positional arguments:", "options:")), text
    assert len(description.split()) >= 4, description


def test_the_epilog_gives_an_example_of_every_command_that_parses(capsys, monkeypatch):
    text = _help([], capsys, monkeypatch)
    examples = [shlex.split(line) for line in text.split("\nexamples", 1)[1].splitlines()[1:] if line.strip()]
    assert [e[:2] for e in examples] == [["egocomp", c] for c in COMMANDS]
    parser = cli.parser()
    for example in examples:
        args = parser.parse_args(example[1:])
        assert args.command == example[1] and callable(args.run)


@pytest.mark.slow
def test_without_the_lab_every_other_command_stays():
    code = (
        "import sys; sys.modules['egocomp.lab'] = None; from egocomp import cli; p = cli.parser(); "
        "print(sorted(next(a for a in p._actions if isinstance(a, cli.Commands)).choices)); "
        "sys.exit(cli.main(['evaluate']))"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    assert r.stdout.strip() == str(sorted(set(COMMANDS) - {"evaluate", "bench"}))
    assert "invalid choice: 'evaluate'" in r.stderr
