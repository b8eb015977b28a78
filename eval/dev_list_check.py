"""Write a fresh development list for the sentiment student, and check it for leaks later.

A development list measures a generator revision only if no revision has seen it. Two steps:

1. ``filter``: from hand-written candidates (CSV: ``text,label,category``) keep those that are
   not, and do not contain, an evaluation or development text, and that the generator does not
   produce, alone or inside a longer text, so that excluding the list from training changes no
   training text. It also saves the texts the generator produces now (``--generated``).
2. ``inside``: after a revision, list the list's texts that hold a generated text the
   generator did not produce when the list was written. The training exclusion does not catch
   these (it drops generated texts that contain a list text, not the reverse), and such a text
   can turn right because the revision generated a piece of it: count it out of the figures.

Examples::

    python eval/dev_list_check.py filter raw.csv corpora/sentiment_dev6.csv --generated gen6.txt
    python eval/dev_list_check.py inside corpora/sentiment_dev6.csv --generated gen6.txt
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from voicereward.language.training import head as st  # noqa: E402
from voicereward.language.training import student  # noqa: E402
from voicereward.language.training.utterances import generate  # noqa: E402
from voicereward.text import normalize  # noqa: E402


def generated_texts() -> set[str]:
    """Every text the generator produces (before the training exclusion)."""
    return {u.text for u in generate().utterances}


def _holds(outer: str, inner: str) -> bool:
    return f" {inner} " in f" {outer} "


def filter_candidates(rows: list[dict[str, str]], generated: set[str]) -> tuple[list, list]:
    """``(kept rows, [(row, why dropped)])``."""
    rule = student.student_exclusions()
    multiword = [g for g in generated if " " in g]
    kept, dropped, seen = [], [], set()
    for row in rows:
        text = normalize(row["text"])
        why = None
        if text in seen:
            why = "a duplicate"
        elif rule.excludes(row["text"]):
            why = "is or contains an evaluation or development text"
        elif text in generated:
            why = "the generator produces it"
        elif " " in text and any(_holds(g, text) for g in multiword):
            why = "it is inside a generated text"
        seen.add(text)
        (dropped.append((row, why)) if why else kept.append(row))
    return kept, dropped


def texts_holding_new_generated(
    texts: list[st.LabelledText], before: set[str], now: set[str]
) -> list[tuple[str, list[str]]]:
    """The list's texts that hold a multi-word generated text absent from ``before``."""
    new = [g for g in now - before if " " in g]
    found = []
    for item in texts:
        inside = [g for g in new if _holds(normalize(item.text), g)]
        if inside:
            found.append((item.text, inside))
    return found


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)
    step = commands.add_parser("filter", help="keep the candidates a fresh list may hold")
    step.add_argument("candidates", type=Path)
    step.add_argument("out", type=Path)
    step.add_argument("--generated", type=Path, required=True, help="save generated texts here")
    check = commands.add_parser("inside", help="list texts holding newly generated texts")
    check.add_argument("list", type=Path)
    check.add_argument("--generated", type=Path, required=True, help="texts saved by filter")
    args = parser.parse_args()

    if args.command == "filter":
        with args.candidates.open(newline="", encoding="utf-8") as handle:
            rows = list(csv.DictReader(handle))
        generated = generated_texts()
        kept, dropped = filter_candidates(rows, generated)
        for row, why in dropped:
            print(f"dropped: {row['text']} ({why})")
        with args.out.open("w", newline="", encoding="utf-8") as handle:
            writer = csv.writer(handle)
            writer.writerow(["text", "label", "category"])
            writer.writerows([r["text"], r["label"], r["category"]] for r in kept)
        args.generated.write_text("\n".join(sorted(generated)) + "\n", encoding="utf-8")
        print(f"kept {len(kept)} of {len(rows)} candidates -> {args.out}")
        return
    before = set(args.generated.read_text(encoding="utf-8").splitlines())
    found = texts_holding_new_generated(st.load_heldout(args.list), before, generated_texts())
    for text, inside in found:
        print(f"{text}: holds {', '.join(inside)}")
    print(f"{len(found)} texts hold a text generated since the list was written")


if __name__ == "__main__":
    main()
