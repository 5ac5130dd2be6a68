"""Every ``python -m ind_sb3.<command> ...`` line of README.md and of the documentation pages is accepted by that
command's own argument parser, so that an option renamed or removed in the code fails here rather than in a
reader's shell. Only the parsing runs: the command stops as soon as its parser has returned."""

from __future__ import annotations

import importlib
import shlex
from typing import Any, NoReturn

import pytest

from ind_sb3 import cli

from .doc_commands import COMMAND, PLACEHOLDERS, documented_commands, documented_pages
from .helpers import PROJECT_ROOT


def _argv(command: str) -> tuple[str, list[str]]:
    match = COMMAND.fullmatch(command)
    assert match, command
    words = [PLACEHOLDERS.get(word, word) for word in shlex.split(match.group(2))]
    return match.group(1), words


class _Parsed(BaseException):
    """Raised by the patched parser once the command line is parsed: the command goes no further."""


def _cases() -> list[tuple[str, str]]:
    cases = []
    for page in documented_pages():
        for number, command in documented_commands(page.read_text(encoding="utf-8")):
            cases.append((f"{page.relative_to(PROJECT_ROOT)}:{number}", command))
    return cases


def _parse(command: str, monkeypatch: pytest.MonkeyPatch) -> int | str | None:
    """Parse ``command`` with its command's parser; ``None`` when it parsed, else the exit code it stopped with."""
    original = cli.ArgumentParser.parse_args

    def parse_only(self: cli.ArgumentParser, args: Any = None, namespace: Any = None) -> NoReturn:
        original(self, args, namespace)
        raise _Parsed

    monkeypatch.setattr(cli.ArgumentParser, "parse_args", parse_only)
    name, argv = _argv(command)
    module = importlib.import_module(f"ind_sb3.{name}")
    try:
        code = module.main(argv)  # returns only when the parser stopped it: a refusal, or --help (0)
    except _Parsed:
        return None
    except SystemExit as exc:
        code = exc.code
    return None if code == 0 else code


CASES = _cases()


def test_the_pages_document_commands_of_every_kind() -> None:
    """The collection finds the commands (fenced, continued, inline) of every command module."""
    names = {_argv(command)[0] for _, command in CASES}
    assert {"run", "evaluate", "replay", "benchmark", "leaderboard", "reproduce", "tune", "crossplay"} <= names
    sample = (
        "```bash\npython -m ind_sb3.run --algo ppo \\\n    --seed 3  # note\n```\n"
        "See `python -m ind_sb3.tune\n--algo dqn`."
    )
    assert documented_commands(sample) == [
        (3, "python -m ind_sb3.run --algo ppo --seed 3"),
        (5, "python -m ind_sb3.tune --algo dqn"),
    ]


@pytest.mark.parametrize(("where", "command"), CASES, ids=[where for where, _ in CASES])
def test_a_documented_command_is_accepted_by_its_parser(where: str, command: str, monkeypatch, capsys) -> None:
    stopped = _parse(command, monkeypatch)
    assert stopped is None, f"{where}: {command!r} is refused ({stopped}): {capsys.readouterr().err.strip()}"


def test_a_stale_option_is_refused(monkeypatch, capsys) -> None:
    assert _parse("python -m ind_sb3.run --episodes 2 --no-such-option", monkeypatch) == 2
    assert "--no-such-option" in capsys.readouterr().err
