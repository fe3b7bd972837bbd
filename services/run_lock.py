"""One learner per run directory: an exclusive lock on ``RUN_DIR/lock`` held while it runs.

The lock is ``flock`` on an open file, so the kernel drops it when the process ends however it
ends: there is no stale lock to clean up. The file holds the holder's pid for the messages.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import time
from collections.abc import Iterator
from pathlib import Path

from icac.services.config import ConfigError

LOCK_NAME = "lock"


class RunDirInUse(ConfigError):
    """Another process holds the run directory's lock (``pid``: -1 when unreadable)."""

    def __init__(self, run_dir: Path, pid: int) -> None:
        who = f"pid {pid}" if pid >= 0 else "another process"
        super().__init__(
            f"{run_dir} is in use by another learner ({who}); a run directory takes one learner "
            "at a time: wait for it or stop it, or choose another run directory"
        )
        self.pid = pid


def _pid_in(path: Path) -> int:
    try:
        return int(path.read_text().strip())
    except (OSError, ValueError):
        return -1


def holder(run_dir: Path, name: str = LOCK_NAME) -> int | None:
    """The pid holding ``run_dir``'s lock (-1 when unreadable), or None when nobody holds it."""
    path = run_dir / name
    try:
        fd = os.open(path, os.O_RDONLY)
    except FileNotFoundError:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        return _pid_in(path)
    else:
        fcntl.flock(fd, fcntl.LOCK_UN)
        return None
    finally:
        os.close(fd)


@contextlib.contextmanager
def hold(run_dir: Path, wait_s: float = 2.0, name: str = LOCK_NAME) -> Iterator[None]:
    """Hold ``run_dir``'s lock for the block; raises RunDirInUse when another process holds it.

    Waits up to ``wait_s`` first, so that a ``holder`` check taking its shared lock for an instant
    does not turn a learner away. ``name``: the lock file (``icac-experiment`` claims a cell with
    its own, so that its learner can take the run's).
    """
    run_dir.mkdir(parents=True, exist_ok=True)
    path = run_dir / name
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        deadline = time.monotonic() + wait_s
        while True:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if time.monotonic() >= deadline:
                    raise RunDirInUse(run_dir, _pid_in(path)) from None
                time.sleep(0.05)
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        yield
    finally:
        os.close(fd)  # closing the descriptor releases the lock


def check_free(run_dir: Path) -> None:
    """Raise RunDirInUse when another process holds ``run_dir``."""
    pid = holder(run_dir)
    if pid is not None:
        raise RunDirInUse(run_dir, pid)
