"""services/list_file_parser.py: arguments from @FILE, one per line, comments skipped."""

from __future__ import annotations

from pathlib import Path

import pytest

from icac.services.list_file_parser import ListFileParser


def parser() -> ListFileParser:
    p = ListFileParser(prog="t")
    p.add_argument("runs", nargs="+")
    p.add_argument("--to", type=int)
    return p


def test_lines_are_arguments_and_comments_and_blank_lines_are_skipped(tmp_path: Path) -> None:
    listed = tmp_path / "set.txt"
    listed.write_text("# the base set\nruns/a\n\n  runs/b   # seed 2, the system\n#runs/c\n")
    args = parser().parse_args(["runs/first", f"@{listed}", "--to", "5"])
    assert args.runs == ["runs/first", "runs/a", "runs/b"]
    assert args.to == 5


def test_a_file_can_hold_flags_too(tmp_path: Path) -> None:
    listed = tmp_path / "set.txt"
    listed.write_text("--to\n7\nruns/a\n")
    assert parser().parse_args([f"@{listed}"]).to == 7


def test_a_missing_file_is_refused_with_its_name(tmp_path: Path, capsys) -> None:
    with pytest.raises(SystemExit) as exit_:
        parser().parse_args([f"@{tmp_path / 'nope.txt'}"])
    assert exit_.value.code == 2
    assert "nope.txt" in capsys.readouterr().err
