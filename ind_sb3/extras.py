"""Optional extras: what needs a package the core install leaves out, and the one line that says how to get it.

``pip install -c constraints.txt -e ".[postgres]"`` (PostgreSQL storage for tuning across machines), ``".[ray]"``
(benchmark cells and tuning workers on a Ray cluster), ``".[video]"`` (``--video`` MP4s); ``".[dev]"`` has all
of them and the test and docs tools.
"""

from __future__ import annotations

import importlib

from ind_sb3.config import ConfigError

__all__ = ["EXTRAS", "require"]

#: extra -> (the module it provides, what needs it).
EXTRAS: dict[str, tuple[str, str]] = {
    "postgres": ("psycopg2", "a PostgreSQL storage"),
    "ray": ("ray", "--ray"),
    "video": ("imageio_ffmpeg", "--video"),
}


def require(extra: str) -> None:
    """Refuse, in one line naming the install command, when ``extra``'s package is not installed.

    :raises ConfigError: e.g. ``--video needs the video extra: pip install -c constraints.txt -e ".[video]"``
    """
    module, what = EXTRAS[extra]
    try:
        importlib.import_module(module)
    except ImportError:
        raise ConfigError(f'{what} needs the {extra} extra: pip install -c constraints.txt -e ".[{extra}]"') from None
