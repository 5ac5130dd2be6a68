"""What every ``python -m ind_sb3.<job>`` entry point shares: one-line errors, exit code 2, readable ``--help``."""

from __future__ import annotations

import argparse
import re
from typing import Any, NoReturn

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
