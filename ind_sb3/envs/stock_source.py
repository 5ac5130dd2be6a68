"""The guard of the reproduced highway-env code: is the installed function's source the one a fast path mirrors?

:mod:`ind_sb3.envs.observation` and :mod:`ind_sb3.envs.fast_sim` reproduce a few highway-env 1.12.1 functions
exactly; each keeps the SHA-256 digests (first 16 hex digits) of their stock source and falls back on
highway-env's own code when an installed version differs.
"""

from __future__ import annotations

import hashlib
import inspect
from collections.abc import Callable, Mapping
from typing import Any

#: The highway-env version whose source the digests are of.
STOCK_VERSION = "1.12.1"


def source_digest(func: Callable[..., Any]) -> str:
    """The digest of a function's source, as the modules record it."""
    return hashlib.sha256(inspect.getsource(func).encode()).hexdigest()[:16]


def source_problems(functions: Mapping[str, Any], digests: Mapping[str, str]) -> list[str]:
    """One line per function whose source is missing or differs from the recorded digest.

    :param functions: the installed functions, by digest key (e.g. ``"utils.lmap"``)
    :param digests: the recorded digests, by the same keys
    :return: the problems, empty when every source matches
    """
    problems = []
    for key, func in functions.items():
        try:
            digest = source_digest(func)
        except (OSError, TypeError):
            problems.append(f"no source for {key}")
            continue
        if digest != digests[key]:
            problems.append(f"{key} differs from highway-env {STOCK_VERSION}")
    return problems
