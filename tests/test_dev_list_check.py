"""eval/dev_list_check.py: the fresh-list filter and the check for texts a revision leaked into."""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).resolve().parent.parent / "eval" / "dev_list_check.py"


def _run(*args: str) -> str:
    done = subprocess.run(
        [sys.executable, str(SCRIPT), *args], capture_output=True, text=True, check=True
    )
    return done.stdout


def _write(path: Path, rows: list[tuple[str, str, str]]) -> Path:
    with path.open("w", newline="", encoding="utf-8") as handle:
        csv.writer(handle).writerows([("text", "label", "category"), *rows])
    return path


def test_filter_keeps_only_texts_no_list_or_generator_holds(tmp_path):
    fresh = "The parrot sings opera on Tuesdays"
    raw = _write(
        tmp_path / "raw.csv",
        [
            ("Could be worse I suppose", "1", "hedge"),  # a development text
            ("That was not splendid", "-1", "negation"),  # the generator produces it
            (fresh, "0", "neutral"),
            (fresh.lower() + ".", "0", "neutral"),  # the same text once normalised
        ],
    )
    out, generated = tmp_path / "list.csv", tmp_path / "generated.txt"
    report = _run("filter", str(raw), str(out), "--generated", str(generated))
    assert "kept 1 of 4" in report
    with out.open(newline="", encoding="utf-8") as handle:
        assert [row["text"] for row in csv.DictReader(handle)] == [fresh]
    assert "that was not splendid" in generated.read_text(encoding="utf-8").splitlines()


def test_inside_lists_texts_holding_a_text_generated_after_the_list(tmp_path):
    listed = _write(
        tmp_path / "list.csv",
        [
            ("Well, that was not splendid, robot", "-1", "negation"),
            ("The parrot sings opera on Tuesdays", "0", "neutral"),
        ],
    )
    before = tmp_path / "before.txt"
    before.write_text("", encoding="utf-8")  # as if the generator had produced nothing then
    report = _run("inside", str(listed), "--generated", str(before))
    assert "Well, that was not splendid, robot: holds" in report
    assert "1 texts hold" in report
    # The generator's texts saved when the list is written: nothing new since, so no leak.
    _run(
        "filter",
        str(_write(tmp_path / "none.csv", [])),
        str(tmp_path / "out.csv"),
        "--generated",
        str(before),
    )
    assert "0 texts hold" in _run("inside", str(listed), "--generated", str(before))
