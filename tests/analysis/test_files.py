import pytest

from trustcbf_highway.analysis.files import atomic_write, write_text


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
