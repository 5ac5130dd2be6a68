"""A Ray cluster as the place where benchmark cells and tuning workers run (``--ray ADDRESS``).

Ray only places the jobs: each job is one Ray task with its own CPU(s), retried up to ``max_retries`` times when
its worker process or node dies (an exception raised by the job itself is not retried: it is a result). Token
authentication stays on: the head, every worker machine and the driver read the same token from the file named
by ``RAY_AUTH_TOKEN_PATH``, so nobody without the token submits work to the cluster. ``ind_sb3`` must be
installed on every machine (``pip install -c constraints.txt -e ".[ray]"``): the tasks import it.
"""

from __future__ import annotations

import contextlib
import logging
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, TypeVar

from ind_sb3.config import ConfigError
from ind_sb3.extras import require

Job = TypeVar("Job")

ADDRESS_HELP = "a Ray cluster address: host:port of its head (ray start --head prints it), 'auto', or RAY_ADDRESS"


def resolve_address(address: str | None) -> str:
    """``--ray`` without a value means ``RAY_ADDRESS`` when set, else ``auto`` (the cluster on this machine)."""
    if address:
        return address
    return os.environ.get("RAY_ADDRESS") or "auto"


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def _check_reachable(address: str) -> None:
    """Fail fast, in one line, on a malformed or closed address (Ray itself waits about a minute)."""
    if address == "auto" or address.startswith("ray://"):
        return
    host, sep, port = address.rpartition(":")
    if not sep or not host or not port.isdigit():
        raise ConfigError(f"bad Ray address {address!r}: expected {ADDRESS_HELP}")
    try:
        with socket.create_connection((host, int(port)), timeout=5):
            pass
    except OSError as exc:
        raise ConfigError(
            f"cannot reach the Ray cluster at {address}: {exc.strerror or exc} (is `ray start --head` running there?)"
        ) from None


def connect(address: str | None) -> str:
    """Connect this process (the driver) to the cluster; return the address used.

    :raises ConfigError: Ray not installed, a bad or unreachable address, a missing token, or a driver whose Ray
        or Python version differs from the cluster's, each in one line
    """
    require("ray")
    import ray

    address = resolve_address(address)
    _check_reachable(address)
    if ray.is_initialized():
        return address
    try:
        ray.init(address=address, logging_level=logging.ERROR, log_to_driver=True)
    except Exception as exc:
        message = _first_line(exc)
        if message.startswith("Version mismatch"):  # Ray's message lists both sides' versions on its next lines
            message = " ".join(str(exc).split()) + " (install the cluster's Ray and Python versions on this machine)"
        if "token" in message.lower():
            message += " (set RAY_AUTH_TOKEN_PATH to the cluster's token file)"
        raise ConfigError(f"cannot connect to the Ray cluster at {address}: {message}") from None
    return address


def disconnect() -> None:
    import ray

    if ray.is_initialized():
        ray.shutdown()


def cluster_cpus() -> int:
    import ray

    return int(ray.cluster_resources().get("CPU", 0))


def run_on_cluster(
    jobs: Sequence[Job],
    function: Callable[[Job], Any],
    on_done: Callable[[Job, Any, BaseException | None], None],
    cpus_per_job: float = 1,
    max_retries: int = 3,
) -> None:
    """Run ``function(job)`` as one Ray task per job; call ``on_done(job, result, error)`` in the driver as each
    ends. Ctrl-C cancels the tasks still outstanding (their results are never delivered).

    :param function: a top-level function of an installed module (the workers import it)
    :param cpus_per_job: CPUs reserved per task
    :param max_retries: retries of a task whose worker process or node died
    """
    import ray

    remote = ray.remote(num_cpus=cpus_per_job, max_retries=max_retries, retry_exceptions=False)(function)
    submitted = {remote.remote(job): job for job in jobs}
    pending = list(submitted)
    try:
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            for ref in ready:
                job = submitted[ref]
                try:
                    result = ray.get(ref)
                except ray.exceptions.RayTaskError as exc:  # the job raised: report its own exception
                    cause = exc.cause if isinstance(exc.cause, BaseException) else exc
                    on_done(job, None, cause)
                    continue
                except ray.exceptions.RayError as exc:  # worker or node lost more often than max_retries
                    on_done(job, None, exc)
                    continue
                on_done(job, result, None)
    except KeyboardInterrupt:
        for ref in pending:
            ray.cancel(ref, force=True)
        raise


def free_port() -> int:
    """A TCP port of 127.0.0.1 that nothing listens on now."""
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


class LocalHead:
    """A single-machine Ray cluster addressed as 127.0.0.1, with its own token, for tests and benchmarks (a context
    manager). Ray 2.61 cannot bind it to loopback: ``ray start`` turns ``--node-ip-address 127.0.0.1`` into the
    machine's own address and its gRPC servers listen on all interfaces, so the token is what keeps others out
    (README, "Many machines (Ray)").

    Runs ``ray start --head --block`` (so that stopping it stops exactly the processes it started, not another
    cluster of this machine), with token authentication on, the dashboard and usage statistics off, and its own
    short temporary folder (Ray's socket paths must fit 107 bytes). Inside the block ``RAY_AUTH_TOKEN_PATH`` names
    its token, for this process and the ones it starts.

    :param num_cpus: CPUs the head offers
    """

    def __init__(self, num_cpus: int = 2) -> None:
        self.num_cpus = num_cpus
        self.address = ""
        self._root: Path | None = None
        self._head: subprocess.Popen[bytes] | None = None
        self._previous_token: str | None = None

    def __enter__(self) -> LocalHead:
        self._root = Path(tempfile.mkdtemp(prefix="ray", dir="/tmp"))
        token = self._root / "token"
        token.write_text(secrets.token_hex(32))
        token.chmod(0o600)
        port = free_port()
        self._previous_token = os.environ.get("RAY_AUTH_TOKEN_PATH")
        os.environ["RAY_AUTH_TOKEN_PATH"] = str(token)
        os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
        ray = str(Path(sys.executable).parent / "ray")
        options = [f"--num-cpus={self.num_cpus}", "--include-dashboard=false", "--disable-usage-stats"]
        options += ["--temp-dir", str(self._root / "t")]
        self._head = subprocess.Popen(
            [ray, "start", "--head", "--block", "--node-ip-address", "127.0.0.1", "--port", str(port), *options],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,
        )
        deadline = time.monotonic() + 60
        while True:
            try:
                socket.create_connection(("127.0.0.1", port), timeout=1).close()
                break
            except OSError:
                if self._head.poll() is not None or time.monotonic() > deadline:
                    self.__exit__()
                    raise RuntimeError("the local Ray head did not start") from None
                time.sleep(0.2)
        time.sleep(2)  # the raylet registers shortly after the GCS port opens
        self.address = f"127.0.0.1:{port}"
        return self

    def __exit__(self, *exc: object) -> None:
        if self._head is not None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self._head.pid, signal.SIGTERM)  # --block: the head stops what it started
            try:
                self._head.wait(timeout=30)
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(self._head.pid, signal.SIGKILL)
            self._head = None
        if self._previous_token is None:
            os.environ.pop("RAY_AUTH_TOKEN_PATH", None)
        else:
            os.environ["RAY_AUTH_TOKEN_PATH"] = self._previous_token
        if self._root is not None:
            shutil.rmtree(self._root, ignore_errors=True)
            self._root = None
