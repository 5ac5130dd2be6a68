"""What every ``python -m ind_sb3.<job>`` entry point shares: one-line errors, exit code 2, readable ``--help``.

:class:`ArgumentParser` reports a bad command line in one line; :func:`command` wraps each ``main(argv)`` so that an
expected error is one ``error: ...`` line with exit code 2 and Ctrl-C is reported as the command chooses.
"""

from __future__ import annotations

import argparse
import functools
import re
import sys
from collections.abc import Callable, Sequence
from typing import Any, NoReturn, Protocol

from ind_sb3.config import ConfigError, closest

# :data:`x`, :func:`~a.b.x`, ... (the "~" shows the last component only, as Sphinx does)
_ROLE = re.compile(r":(?:data|func|class|meth|attr|mod|obj|exc|const):`(~?)([^`]+)`")
_LITERAL = re.compile(r"``([^`]+)``")
_BLOCK_MARKER = re.compile(r"(\S)::$", re.MULTILINE)  # "Examples::" introduces a reST literal block
_CHOICE = re.compile(r"invalid choice: '([^']*)' \(choose from (.*)\)$")


def plain_text(doc: str | None) -> str | None:
    """A reST docstring as terminal text: roles and inline literals without their markup.

    ``:data:`X``` and ````x```` become ``X`` and ``x``, and ``Examples::`` becomes ``Examples:``.
    """
    if doc is None:
        return None
    text = _ROLE.sub(lambda m: m.group(2).rsplit(".", 1)[-1] if m.group(1) else m.group(2), doc)
    text = _LITERAL.sub(r"\1", text)
    return _BLOCK_MARKER.sub(r"\1:", text)


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Keeps the description's line breaks and shows every option's default that means something.

    Like argparse's ``ArgumentDefaultsHelpFormatter``, but silent for defaults that say nothing (None, False,
    an empty list) and for help texts that already describe their default.
    """

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help or ""
        default = action.default
        if (
            "default" in text
            or default is None
            or default is False
            or default == []
            or default is argparse.SUPPRESS
            or not (action.option_strings or action.nargs in (argparse.OPTIONAL, argparse.ZERO_OR_MORE))
        ):
            return action.help
        shown = " ".join(map(str, default)) if isinstance(default, list | tuple) else "%(default)s"
        return f"{text} (default: {shown})" if text else f"default: {shown}"


class ArgumentParser(argparse.ArgumentParser):
    """argparse that reports a bad command line in one line (exit code 2), not a usage dump.

    The description (usually the entry point's module docstring) is shown without its reST markup, option
    defaults are shown, and an invalid choice gets the closest valid ones.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("formatter_class", HelpFormatter)
        if "description" in kwargs:
            kwargs["description"] = plain_text(kwargs["description"])
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> NoReturn:
        match = _CHOICE.search(message)
        if match:  # argparse names the choices but not the closest one
            choices = re.findall(r"'([^']*)'", match.group(2))
            message = (
                f"{message[: match.start()]}invalid choice: {match.group(1)!r}{closest(match.group(1), choices)}; "
                f"choose from {match.group(2)}"
            )
        self.exit(2, f"error: {message} (see {self.prog} --help)\n")


def check_evaluation_counts(episodes: int | None, seed: int | None) -> None:
    """The one-line refusals of an evaluation's ``--episodes`` (>= 1) and ``--seed`` (>= 0; ``None``: not given).

    :raises ConfigError: naming the option and what it takes
    """
    if episodes is not None and episodes < 1:
        raise ConfigError(f"--episodes must be an integer >= 1, got {episodes}")
    if seed is not None and seed < 0:
        raise ConfigError(f"--seed must be an integer >= 0, got {seed}")


#: Exit code of a command stopped by Ctrl-C (128 + SIGINT, as a shell reports it).
INTERRUPTED = 130


class Command(Protocol):
    """A command's ``main``: the arguments without the program name (None: ``sys.argv[1:]``) in, the exit code out."""

    def __call__(self, argv: Sequence[str] | None = None) -> int: ...


def command(
    errors: tuple[type[Exception], ...] = (ConfigError,), interrupted: str | None = None
) -> Callable[[Command], Command]:
    """The scaffolding every ``python -m ind_sb3.<command>``'s ``main(argv)`` shares, as a decorator.

    ``--help`` and a bad command line end with the exit code argparse gives (0, or 2 after its one-line message,
    :class:`ArgumentParser`); an expected error (``errors``: a :class:`~ind_sb3.config.ConfigError`, and for the
    commands that read boards a :class:`~ind_sb3.results.schema.LeaderboardError`) prints ``error: <message>`` in
    one line on stderr and gives exit code 2; with ``interrupted``, Ctrl-C prints that line and gives
    :data:`INTERRUPTED` (without it, KeyboardInterrupt propagates).

    :param errors: the exception classes reported in one line
    :param interrupted: the line printed on Ctrl-C, or None
    """

    def decorate(main: Command) -> Command:
        @functools.wraps(main)
        def wrapped(argv: Sequence[str] | None = None) -> int:
            try:
                return main(argv)
            except SystemExit as exc:  # --help, or a bad command line already reported in one line
                return exc.code if isinstance(exc.code, int) else 0 if exc.code is None else 2
            except errors as exc:
                print(f"error: {' '.join(str(exc).split())}", file=sys.stderr)
                return 2
            except KeyboardInterrupt:
                if interrupted is None:
                    raise
                print(interrupted, file=sys.stderr)
                return INTERRUPTED

        return wrapped

    return decorate
