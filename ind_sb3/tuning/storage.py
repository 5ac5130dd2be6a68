"""Where a study lives: storage URLs, opening Optuna's RDB or journal storage, the PostgreSQL creation lock.

Workers started together on a new database take turns creating Optuna's tables (and, in
:func:`ind_sb3.tuning.study.create_or_load_study`, the study) under :func:`creation_lock`.
"""

from __future__ import annotations

import contextlib
import random
import time
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import optuna
from optuna.storages import BaseStorage, RetryHeartbeatStaleTrialCallback

from ind_sb3.config import ConfigError
from ind_sb3.extras import require
from ind_sb3.results.atomic import atomic_path
from ind_sb3.tuning.settings import TuneSettings

#: URL schemes of Optuna's RDB storage that ind_sb3 accepts (a ``+driver`` suffix is allowed).
RDB_SCHEMES = ("sqlite", "postgresql", "mysql")

#: PostgreSQL advisory lock ("ind_sb3" in ASCII) under which a worker creates Optuna's tables, and creates a study
#: with its first trial: workers started together on a new database take turns instead of racing (concurrent
#: CREATE TYPE / CREATE TABLE fail with UniqueViolation on pg_type_typname_nsp_index). Advisory locks are per
#: database, and the server releases them when the holding connection ends, also when its worker is killed.
CREATION_LOCK_KEY = int.from_bytes(b"ind_sb3", "big")
#: Seconds a worker waits for that lock before giving up with a message (a creation takes well under a second).
CREATION_LOCK_TIMEOUT_S = 120
#: Attempts at opening an RDB storage whose tables another process is creating at the same moment (SQLite and
#: MySQL have no advisory lock here; on PostgreSQL a process outside ind_sb3 may be creating them).
_CREATION_ATTEMPTS = 5


def shown_url(url: str) -> str:
    """The URL for messages and file headers, without its password."""
    try:
        from sqlalchemy.engine import make_url

        return make_url(url).render_as_string(hide_password=True)
    except Exception:  # an unparsable URL is shown as given: it has no password field then
        return url


def storage_kind(storage: str) -> str:
    """``"rdb"`` or ``"journal"``.

    :raises ConfigError: for any other URL scheme, or a file path that is not a ``.log`` journal
    """
    accepted = "sqlite:///FILE.db, postgresql://USER@HOST:PORT/DB, or a journal file path ending in .log"
    if "://" in storage:
        scheme = storage.split("://", 1)[0].split("+", 1)[0].lower()
        if scheme in RDB_SCHEMES:
            return "rdb"
        raise ConfigError(f"unsupported storage URL {shown_url(storage)!r}: give {accepted}")
    if storage.endswith(".log"):
        return "journal"
    raise ConfigError(f"unsupported storage {storage!r}: give {accepted}")


def rdb_url(url: str) -> str:
    """The SQLAlchemy URL of a storage URL, with the driver ind_sb3 installs."""
    # SQLAlchemy 2.1 maps a bare postgresql:// to psycopg 3; ind_sb3 depends on psycopg2.
    return "postgresql+psycopg2://" + url.split("://", 1)[1] if url.startswith("postgresql://") else url


def _engine_kwargs(url: str) -> dict[str, Any]:
    engine_kwargs: dict[str, Any] = {"pool_pre_ping": True}
    if url.startswith("postgresql"):
        # An unreachable host fails in seconds, not after the OS's TCP timeout.
        engine_kwargs["connect_args"] = {"connect_timeout": 10}
    return engine_kwargs


@contextlib.contextmanager
def creation_lock(storage: str) -> Iterator[None]:
    """Hold ind_sb3's PostgreSQL advisory lock (:data:`CREATION_LOCK_KEY`) on the storage's database.

    Other storages get no lock: the journal file serialises its writers itself, SQLite and MySQL rely on the
    retry of :func:`open_storage`. The lock lives on its own autocommit connection, so no transaction stays open
    while it is held.

    :param storage: the storage URL or journal path, as given on the command line
    :raises ConfigError: when another holder kept the lock for :data:`CREATION_LOCK_TIMEOUT_S` seconds
    :raises sqlalchemy.exc.OperationalError: when the server cannot be reached
    """
    url = rdb_url(storage)
    if not url.startswith("postgresql"):
        yield
        return
    import sqlalchemy

    engine = sqlalchemy.create_engine(
        url,
        poolclass=sqlalchemy.pool.NullPool,
        isolation_level="AUTOCOMMIT",
        connect_args=_engine_kwargs(url).get("connect_args", {}),
    )
    try:
        with engine.connect() as connection:
            connection.execute(sqlalchemy.text(f"SET lock_timeout = '{CREATION_LOCK_TIMEOUT_S}s'"))
            try:
                connection.execute(sqlalchemy.text("SELECT pg_advisory_lock(:key)"), {"key": CREATION_LOCK_KEY})
            except sqlalchemy.exc.OperationalError as exc:
                if getattr(exc.orig, "pgcode", None) != "55P03":  # lock_not_available: the timeout
                    raise
                raise ConfigError(
                    f"storage {shown_url(storage)}: waited {CREATION_LOCK_TIMEOUT_S} s for another worker to "
                    f"finish creating Optuna's tables or the study (advisory lock {CREATION_LOCK_KEY} is held: "
                    "see pg_locks)"
                ) from None
            try:
                yield
            finally:
                # A failed unlock must not hide the body's exception: closing the connection releases the lock.
                with contextlib.suppress(sqlalchemy.exc.SQLAlchemyError):
                    connection.execute(sqlalchemy.text("SELECT pg_advisory_unlock(:key)"), {"key": CREATION_LOCK_KEY})
    finally:
        engine.dispose()


def _lost_creation_race(exc: Exception) -> bool:
    # Another process created a table, type or version row between Optuna's check and its CREATE / INSERT.
    import sqlalchemy.exc

    return isinstance(exc, sqlalchemy.exc.IntegrityError) or "already exists" in str(exc).lower()


def open_storage(settings: TuneSettings) -> BaseStorage:
    """Open the study's storage: Optuna's RDB storage with heartbeats, or an embedded journal file.

    RDB storages record a heartbeat of every running trial; a trial whose worker died (no heartbeat for
    ``grace_period`` seconds) is failed by the next worker that starts a trial, and
    :class:`~optuna.storages.RetryHeartbeatStaleTrialCallback` enqueues a copy with the same parameters. The
    journal file has no heartbeats: :func:`ind_sb3.tuning.study.release_dead_trials` does the same for trials
    of dead local processes.

    Optuna creates its tables on first use. Workers started together on a new database would race to create
    them: on PostgreSQL one creates them under :func:`creation_lock` while the others wait; on every RDB, an
    attempt that still lost such a race (a duplicate table, type or row) is retried.

    :raises ConfigError: when the URL is unsupported, the storage cannot be reached, or its tables cannot be
        created or read
    """
    import sqlalchemy.exc

    if storage_kind(settings.storage) == "journal":
        from optuna.storages.journal import JournalFileBackend, JournalStorage

        path = Path(settings.storage)
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            # Absolute: Optuna's lock is a symlink <file>.lock -> <file> as given, resolved beside the lock. A
            # relative target (tuning/studies/x.log) dangles, so a lock left by a killed worker could never be
            # recognised as stale (Optuna's grace period stats the link) and every later command would wait forever.
            return JournalStorage(JournalFileBackend(str(path.resolve())))
        except OSError as exc:
            raise ConfigError(f"cannot open journal storage {str(path)!r}: {exc.strerror or exc}") from None
    url = rdb_url(settings.storage)
    shown = shown_url(settings.storage)
    if url.startswith("postgresql"):
        require("postgres")

    def first_line(exc: BaseException) -> str:
        cause = exc.orig if isinstance(exc, sqlalchemy.exc.DBAPIError) and exc.orig is not None else exc
        return (str(cause).strip().splitlines() or [type(exc).__name__])[0]

    try:
        with creation_lock(settings.storage):
            for attempt in range(1, _CREATION_ATTEMPTS + 1):
                try:
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
                        return optuna.storages.RDBStorage(
                            url,
                            engine_kwargs=_engine_kwargs(url),
                            heartbeat_interval=settings.heartbeat,
                            grace_period=settings.grace_period,
                            heartbeat_stale_trial_callback=RetryHeartbeatStaleTrialCallback(
                                max_retry=settings.max_retry
                            ),
                        )
                except sqlalchemy.exc.DBAPIError as exc:
                    if attempt == _CREATION_ATTEMPTS or not _lost_creation_race(exc):
                        raise
                    time.sleep(random.uniform(0.1, 0.3) * attempt)  # let the winner finish its tables
    except ConfigError:  # creation_lock's message (ConfigError is a ValueError: keep it from the next branch)
        raise
    except (sqlalchemy.exc.ArgumentError, ImportError, ValueError) as exc:  # unparsable URL, unknown driver
        raise ConfigError(f"bad storage URL {shown}: {first_line(exc)}") from None
    except sqlalchemy.exc.OperationalError as exc:
        if _lost_creation_race(exc):
            raise ConfigError(f"storage {shown}: creating Optuna's tables failed: {first_line(exc)}") from None
        raise ConfigError(f"cannot connect to storage {shown}: {first_line(exc)}") from None
    except (sqlalchemy.exc.SQLAlchemyError, optuna.exceptions.StorageInternalError, RuntimeError) as exc:
        # Not the URL's fault: e.g. a lost creation race after every retry, missing privileges, or tables of
        # an Optuna version this one cannot read (RuntimeError, with Optuna's upgrade command).
        raise ConfigError(f"storage {shown}: creating or reading Optuna's tables failed: {first_line(exc)}") from None
    raise AssertionError("unreachable: the last attempt returns or raises")


def check_copy_target(study_name: str, source: str, path: Path) -> None:
    """Refuse a ``--copy-to`` file before any trial runs: not a journal path, the study's own storage, or a file
    holding another study (see :func:`copy_to_journal`).

    :raises ConfigError: in one line, saying why
    """
    from optuna.storages.journal import JournalFileBackend, JournalStorage

    path = Path(path)
    if "://" in str(path) or not str(path).endswith(".log"):
        raise ConfigError(f"--copy-to {str(path)!r}: give a journal file path ending in .log")
    if storage_kind(source) == "journal" and Path(source).resolve() == path.resolve():
        raise ConfigError(f"--copy-to {str(path)!r} is the study's own storage: give another file")
    if path.exists():
        try:
            summaries = optuna.get_all_study_summaries(JournalStorage(JournalFileBackend(str(path))))
        except Exception as exc:  # not a journal (any parse error of the backend)
            raise ConfigError(f"--copy-to {str(path)!r} is not a readable journal file: {exc}") from None
        held = [s.study_name for s in summaries]
        if held != [study_name]:
            raise ConfigError(
                f"--copy-to {str(path)!r} holds {', '.join(map(repr, held)) or 'no study'}, not only study "
                f"{study_name!r}: give another file"
            )


def copy_to_journal(study_name: str, storage: BaseStorage, source: str, path: Path) -> Path:
    """Copy a study (from any storage, e.g. a PostgreSQL one) to a journal file a clone can read.

    The copy is written to a temporary file and moved into place, so a reader never sees half a study. A file
    that holds only this study (an earlier copy) is replaced by the newer copy: trials are never deleted from a
    study, so nothing is lost. A file that holds anything else is refused.

    :param study_name: the study
    :param storage: its open storage
    :param source: the storage's URL or journal path, as given (a study is not copied onto its own file)
    :param path: the journal file (``*.log``)
    :return: ``path``
    :raises ConfigError: when the path is not a journal file, is the study's own storage, holds another study,
        or cannot be written
    """
    from optuna.storages.journal import JournalFileBackend, JournalStorage

    path = Path(path)
    check_copy_target(study_name, source, path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        # The journal backend creates its own file at the temporary path.
        with atomic_path(path, suffix=".log") as temporary, warnings.catch_warnings():
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            optuna.copy_study(
                from_study_name=study_name,
                from_storage=storage,
                to_storage=JournalStorage(JournalFileBackend(str(temporary))),
            )
    except OSError as exc:
        raise ConfigError(f"cannot write --copy-to {str(path)!r}: {exc.strerror or exc}") from None
    return path
