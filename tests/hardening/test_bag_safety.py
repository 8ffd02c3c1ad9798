"""Bag output safety: --overwrite replaces only a bag, atomically; an input is never the output."""

from __future__ import annotations

from pathlib import Path

import pytest

from coopmap.cli import main
from coopmap.errors import BagError
from coopmap.ros.bag import (
    _TYPESTORE,
    BagMessage,
    bag_info,
    merge_bags,
    read_bag,
    recognised_bag,
    write_messages,
)

STRING = "std_msgs/msg/String"


def _bag(path: Path, n: int, topic: str = "/chatter", storage: str = "mcap") -> Path:
    cls = _TYPESTORE.types[STRING]
    msgs = [
        BagMessage(
            topic, STRING, k * 1000, bytes(_TYPESTORE.serialize_cdr(cls(data=f"m{k}"), STRING))
        )
        for k in range(n)
    ]
    write_messages(path, msgs, storage)  # type: ignore[arg-type]
    return path


def test_overwrite_refuses_a_folder_that_is_not_a_bag(tmp_path: Path) -> None:
    src = _bag(tmp_path / "src", 3)
    precious = tmp_path / "precious"
    precious.mkdir()
    (precious / "thesis.tex").write_text("hi\n")
    with pytest.raises(
        BagError, match=r"refusing to overwrite .*precious: it is not a rosbag2 bag"
    ):
        merge_bags([src], precious, overwrite=True)
    assert (precious / "thesis.tex").read_text() == "hi\n"
    # a bag with a stranger file inside is not recognised either
    _bag(tmp_path / "b", 2)
    (tmp_path / "b" / "notes.txt").write_text("mine\n")
    assert not recognised_bag(tmp_path / "b")
    with pytest.raises(BagError, match="refusing to overwrite"):
        merge_bags([src], tmp_path / "b", overwrite=True)
    assert (tmp_path / "b" / "notes.txt").is_file()
    # nor is a plain file
    (tmp_path / "f.mcap").write_text("x")
    with pytest.raises(BagError, match="refusing to overwrite"):
        merge_bags([src], tmp_path / "f.mcap", overwrite=True)


def test_output_may_not_be_an_input_or_above_one(tmp_path: Path) -> None:
    a = _bag(tmp_path / "runs" / "a", 5)
    b = _bag(tmp_path / "runs" / "b", 4)
    with pytest.raises(BagError, match="is one of the inputs"):
        merge_bags([a, b], a, overwrite=True)
    with pytest.raises(BagError, match="a folder above the input"):
        merge_bags([a, b], tmp_path / "runs", overwrite=True)
    with pytest.raises(BagError, match="inside the input"):
        merge_bags([a, b], a / "merged")
    assert bag_info(a)["messages"] == 5 and bag_info(b)["messages"] == 4


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_overwrite_replaces_a_bag_and_leaves_no_partial(tmp_path: Path, storage: str) -> None:
    old = _bag(tmp_path / "out", 7, storage=storage)
    assert recognised_bag(old)
    src = _bag(tmp_path / "src", 3, "/other")
    with pytest.raises(BagError, match="exists already"):
        merge_bags([src], old)
    assert merge_bags([src], old, storage, overwrite=True) == 3  # type: ignore[arg-type]
    assert bag_info(old)["topics"] == {"/other": {"type": STRING, "count": 3}}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "src"]


def test_failed_write_keeps_the_old_bag(tmp_path: Path) -> None:
    old = _bag(tmp_path / "out", 7)

    def messages():  # type: ignore[no-untyped-def]
        yield from read_bag(old)
        raise RuntimeError("disk on fire")

    with pytest.raises(RuntimeError, match="disk on fire"):
        write_messages(old, messages(), overwrite=True)
    assert bag_info(old)["messages"] == 7
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_cli_merge_refusals_are_one_line_exit_2(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    a = _bag(tmp_path / "a", 5)
    (tmp_path / "precious").mkdir()
    (tmp_path / "precious" / "thesis.tex").write_text("hi\n")
    for out in (tmp_path / "precious", a):
        with pytest.raises(SystemExit) as exc:
            main(["bag", "merge", str(a), "--out", str(out), "--overwrite"])
        assert exc.value.code == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith("error:") and "Traceback" not in err
    assert (tmp_path / "precious" / "thesis.tex").exists()
    assert bag_info(a)["messages"] == 5
