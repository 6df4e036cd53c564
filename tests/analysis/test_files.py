import os
import subprocess
import sys
import textwrap

import pytest

from trustcbf_highway.analysis.files import (
    LOCK_NAME,
    FolderLock,
    atomic_write,
    remove_stale_temp_files,
    temp_path,
    write_text,
)
from trustcbf_highway.errors import BenchmarkError


def test_write_text_replaces_atomically(tmp_path):
    path = tmp_path / "a.txt"
    write_text(path, "one")
    write_text(path, "two")
    assert path.read_text() == "two"
    assert [p.name for p in tmp_path.iterdir()] == ["a.txt"]


def test_a_failing_write_leaves_nothing_half_written(tmp_path):
    path = tmp_path / "b.txt"
    write_text(path, "kept")

    def boom(tmp):
        tmp.write_text("partial")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError, match="disk full"):
        atomic_write(path, boom)
    assert path.read_text() == "kept"
    assert [p.name for p in tmp_path.iterdir()] == ["b.txt"]


# -- one run per folder, temp files that belong to their run -----------------------------------
_HOLDER = textwrap.dedent(
    """
    import sys, time
    from trustcbf_highway.analysis.files import FolderLock
    lock = FolderLock(sys.argv[1]).acquire()
    print("locked", flush=True)
    time.sleep(60)
    """
)


def _holder(folder):
    proc = subprocess.Popen(
        [sys.executable, "-c", _HOLDER, str(folder)], stdout=subprocess.PIPE, text=True
    )
    assert proc.stdout.readline().strip() == "locked"
    return proc


def test_a_folder_in_use_is_refused_naming_the_pid_and_a_dead_owner_is_taken_over(tmp_path):
    proc = _holder(tmp_path)
    try:
        with pytest.raises(BenchmarkError, match=rf"in use by another run \(pid {proc.pid} on"):
            FolderLock(tmp_path).acquire()
    finally:
        proc.kill()
        proc.wait()
    # the owner was killed (no clean-up ran): its lock is free, the file names the dead pid
    assert str(proc.pid) in (tmp_path / LOCK_NAME).read_text()
    with FolderLock(tmp_path) as lock:
        assert str(os.getpid()) in lock.path.read_text()
        with pytest.raises(BenchmarkError, match=rf"pid {os.getpid()}"):
            FolderLock(tmp_path).acquire()  # a second lock in the same process too
    FolderLock(tmp_path).acquire().release()


def test_the_exclusive_file_fallback_takes_over_a_dead_pid(tmp_path, monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_fcntl(name, *args, **kwargs):
        if name == "fcntl":
            raise ImportError("no fcntl here")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_fcntl)
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True).stdout.strip()  # fmt: skip
    (tmp_path / LOCK_NAME).write_text(f'{{"pid": {dead}, "host": "h", "started": "s"}}')
    lock = FolderLock(tmp_path).acquire()
    assert str(os.getpid()) in (tmp_path / LOCK_NAME).read_text()
    proc = _holder(tmp_path / "other")  # a live pid in a lock file is respected
    try:
        (tmp_path / "x").mkdir()
        (tmp_path / "x" / LOCK_NAME).write_text(f'{{"pid": {proc.pid}}}')
        with pytest.raises(BenchmarkError, match=rf"pid {proc.pid}"):
            FolderLock(tmp_path / "x").acquire()
    finally:
        proc.kill()
        proc.wait()
    lock.release()
    assert not (tmp_path / LOCK_NAME).exists()


def test_only_temp_files_of_dead_processes_are_removed(tmp_path):
    proc = _holder(tmp_path / "held")
    try:
        mine = temp_path(tmp_path / "a.json")
        mine.write_text("mine")
        live = tmp_path / f".b.json.{proc.pid}-abcd.tmp"
        live.write_text("live")
        dead_pid = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                                  capture_output=True, text=True).stdout.strip()  # fmt: skip
        dead = tmp_path / f".c.json.{dead_pid}-beef.tmp"
        dead.write_text("dead")
        legacy = tmp_path / f".d.json.{dead_pid}.tmp"  # the old naming, also from a dead pid
        legacy.write_text("dead")
        assert sorted(remove_stale_temp_files(tmp_path)) == sorted([dead, legacy])
        assert mine.exists() and live.exists()
    finally:
        proc.kill()
        proc.wait()
