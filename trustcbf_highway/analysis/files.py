"""Atomic file writes and one run per output folder.

Every result file of the runner and the reports is written to a temporary file in the same
folder and moved into place with :func:`os.replace` (atomic on POSIX and Windows); on any error
the temporary file is removed and the error propagates. A temporary file names the process that
writes it (``.<name>.<pid>-<token>.tmp``), so that a clean-up only ever removes the files of
runs that are no longer alive (:func:`remove_stale_temp_files`), never those of a live one.

:class:`FolderLock` makes a folder belong to one run at a time: a lock file ``.lock`` holding the
owner's pid, host and start time, locked with ``fcntl.flock`` where available (the OS releases it
when the owner dies, however it dies) and otherwise created exclusively, with the lock of a dead
pid taken over.
"""

from __future__ import annotations

import json
import os
import re
import secrets
import socket
import time
from collections.abc import Callable
from pathlib import Path
from types import TracebackType
from typing import Any

from trustcbf_highway.errors import BenchmarkError

__all__ = [
    "atomic_write",
    "write_text",
    "temp_path",
    "remove_stale_temp_files",
    "pid_alive",
    "FolderLock",
    "LOCK_NAME",
]

#: Name of the lock file of a folder.
LOCK_NAME = ".lock"
_TEMP = re.compile(r"\..+\.(\d+)(?:-[0-9a-f]+)?\.tmp")


def temp_path(path: Path) -> Path:
    """A fresh temporary path next to ``path`` naming this process: ``.<name>.<pid>-<hex>.tmp``."""
    path = Path(path)
    return path.with_name(f".{path.name}.{os.getpid()}-{secrets.token_hex(4)}.tmp")


def atomic_write(path: Path, write: Callable[[Path], None]) -> Path:
    """Call ``write(tmp)`` for a temporary path next to ``path``, then move it to ``path``."""
    path = Path(path)
    tmp = temp_path(path)
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def write_text(path: Path, text: str) -> Path:
    """Atomically write ``text`` (UTF-8) to ``path``."""
    return atomic_write(path, lambda tmp: tmp.write_text(text, encoding="utf-8"))


def pid_alive(pid: int) -> bool:
    """True if a process with this pid exists on this machine (it may belong to another user)."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    except OSError:
        return False
    return True


def remove_stale_temp_files(folder: Path) -> list[Path]:
    """Remove the temporary files in ``folder`` (not recursive) left by processes that are no
    longer alive; files of live processes (this one included) are kept. Returns the removed."""
    removed = []
    folder = Path(folder)
    if not folder.is_dir():
        return removed
    for p in folder.glob(".*.tmp"):
        match = _TEMP.fullmatch(p.name)
        if match is None or pid_alive(int(match.group(1))):
            continue
        p.unlink(missing_ok=True)
        removed.append(p)
    return removed


def _read_owner(path: Path) -> dict[str, Any]:
    try:
        owner = json.loads(path.read_text(encoding="utf-8") or "{}")
    except (OSError, ValueError):
        return {}
    return owner if isinstance(owner, dict) else {}


class FolderLock:
    """Exclusive ownership of ``folder`` by this process (a context manager).

    Parameters
    ----------
    folder : Path
        Created if missing; the lock file is ``folder/.lock``.
    what : str
        Named in the error, e.g. ``"benchmark output folder"``.

    Raises
    ------
    BenchmarkError
        On :meth:`acquire` when another live process holds the folder; the message names its
        pid, host and start time.
    """

    def __init__(self, folder: Path, what: str = "folder"):
        self.folder = Path(folder)
        self.path = self.folder / LOCK_NAME
        self.what = what
        self._fd: int | None = None

    def _busy(self, owner: dict[str, Any]) -> BenchmarkError:
        pid = owner.get("pid", "?")
        host = owner.get("host", "?")
        started = owner.get("started", "?")
        return BenchmarkError(
            f"{self.what} {str(self.folder)!r} is in use by another run (pid {pid} on {host}, "
            f"started {started}); wait for it to finish, stop it, or use another folder "
            f"(the lock is {str(self.path)!r})"
        )

    def _owner_text(self) -> str:
        started = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime())
        return json.dumps({"pid": os.getpid(), "host": socket.gethostname(), "started": started})

    def acquire(self) -> FolderLock:
        self.folder.mkdir(parents=True, exist_ok=True)
        try:
            import fcntl
        except ImportError:  # no flock (Windows): an exclusive file, stale pids taken over
            return self._acquire_exclusive()
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            raise self._busy(_read_owner(self.path)) from None
        os.ftruncate(fd, 0)
        os.write(fd, self._owner_text().encode())
        self._fd = fd
        return self

    def _acquire_exclusive(self) -> FolderLock:
        for _ in range(3):
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_EXCL, 0o644)
            except FileExistsError:
                owner = _read_owner(self.path)
                pid = owner.get("pid")
                if isinstance(pid, int) and pid_alive(pid) and pid != os.getpid():
                    raise self._busy(owner) from None
                stale = self.path.with_name(f"{LOCK_NAME}.{os.getpid()}.stale")
                try:  # take the dead run's lock over (one taker wins the rename)
                    os.replace(self.path, stale)
                    stale.unlink(missing_ok=True)
                except FileNotFoundError:
                    pass
                continue
            os.write(fd, self._owner_text().encode())
            self._fd = fd
            return self
        raise self._busy(_read_owner(self.path))

    def release(self) -> None:
        if self._fd is None:
            return
        fd, self._fd = self._fd, None
        try:
            import fcntl
        except ImportError:
            os.close(fd)
            self.path.unlink(missing_ok=True)
            return
        os.ftruncate(fd, 0)  # keep the file (unlinking a flocked file races with a new owner)
        fcntl.flock(fd, fcntl.LOCK_UN)
        os.close(fd)

    def __enter__(self) -> FolderLock:
        return self.acquire()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.release()
