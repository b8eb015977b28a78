"""The sentiment model on the natural-feedback corpus's texts (issue 28, deliverable 4).

Reads ``corpora/natural/fit.csv`` or ``validation.csv`` (never ``evaluation.csv``: it is
frozen, read once by the lead) and scores the texts with a student weights file (default: the
committed one). Reports, per the corpus README's rule 4:

- sign accuracy over the verdict texts (sign +1/-1), overall and per kind; a verdict text is
  *wrong* when its score has the opposite sign and *weak* when ``|score| < 0.5`` (counted
  apart: a weak score is a near-abstention, a wrong one is harm);
- for the no-verdict texts (sign 0) the share with ``|score| < 0.5`` (and the ones above);
- the dataset reference-text accuracy (``corpora/feedback_phrases.csv``; must stay >= 98%).

``--asr-confusions``: the same figures on the development list of the ASR's own confusions
(rule 4): the default Whisper transcripts of the **validation** clips (both voices' families
and conditions, cached by ``eval/natural_gate.py transcribe``) that differ from their
reference, labelled by the training rule (:func:`voicereward.language.training.natural.
confusion_utterances`: the reference's sign when every verdict word survived, no verdict when
none did, the rest counted apart as ambiguous). The list is written to
``eval/results/natural/asr_confusions_validation.csv``.

Examples::

    OMP_NUM_THREADS=1 nice -n 10 python eval/natural_sentiment.py
    python eval/natural_sentiment.py --weights /tmp/candidate.safetensors --json out.json
    python eval/natural_sentiment.py --asr-confusions --json out.json
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import defaultdict
from pathlib import Path
from typing import Any

from voicereward.language.training import head as st
from voicereward.language.training import natural

NO_VERDICT_MAX = natural.NO_VERDICT_MAX  # rule 4: no-verdict texts must score |s| below this
SPLITS = ("fit", "validation")  # evaluation is frozen: not readable from here


def read_split(split: str) -> list[dict[str, Any]]:
    """Rows ``{text, sign, kind}`` of a natural corpus split (fit or validation)."""
    if split not in SPLITS:
        raise SystemExit(f"split must be one of {SPLITS}, got {split!r} (evaluation is frozen)")
    path = natural.NATURAL_DIR / f"{split}.csv"
    return [{"text": t, "sign": s, "kind": k} for t, s, k in natural.read_natural(path)]


CONFUSIONS = (
    Path(__file__).resolve().parent / "results" / "natural" / "asr_confusions_validation.csv"
)


def confusion_rows() -> tuple[list[dict[str, Any]], dict[str, int]]:
    """The development list of the ASR's confusions on validation (the module doc), and the
    counts of the clips left out (same transcript, ambiguous)."""
    import csv

    import natural_gate  # the clips and the transcript cache (eval/, beside this script)

    cache = natural_gate.transcriber("default")
    clips = natural_gate.natural_clips("validation")
    heard = [(c, natural_gate.cached(cache, c.path)) for c in clips]
    missing = sum(h is None for _, h in heard)
    if missing:
        raise SystemExit(
            f"{missing} validation clips have no cached transcript: run "
            "eval/natural_gate.py transcribe --settings default first"
        )
    CONFUSIONS.parent.mkdir(parents=True, exist_ok=True)
    with CONFUSIONS.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(["text", "transcript", "sign", "voice", "condition"])
        for clip, transcript in heard:
            writer.writerow([clip.text, transcript["text"], clip.sign, clip.voice, clip.condition])
    utterances, skipped = natural.confusion_utterances(
        CONFUSIONS, natural.VALIDATION_PATH, natural.verdict_words()
    )
    rows = [{"text": u.text, "sign": u.label, "kind": u.kind} for u in utterances]
    return rows, {"clips": len(clips), **skipped}


def measure(model: Any, rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Sign accuracy by kind, no-verdict share, and the per-text scores of ``rows``."""
    scores = model.score_batch([r["text"] for r in rows])
    by_kind: dict[str, list[bool]] = defaultdict(list)
    wrong, weak, loud = [], [], []
    quiet = 0
    for row, score in zip(rows, scores, strict=True):
        if row["sign"] == 0:
            if abs(score) < NO_VERDICT_MAX:
                quiet += 1
            else:
                loud.append((row["text"], round(score, 3)))
            continue
        right = (score > 0) == (row["sign"] > 0) and score != 0
        by_kind[row["kind"]].append(right)
        if not right:
            wrong.append((row["kind"], row["text"], round(score, 3)))
        elif abs(score) < NO_VERDICT_MAX:
            weak.append((row["kind"], row["text"], round(score, 3)))
    verdicts = [ok for oks in by_kind.values() for ok in oks]
    no_verdict = sum(r["sign"] == 0 for r in rows)
    return {
        "verdict_texts": len(verdicts),
        "sign_accuracy": sum(verdicts) / len(verdicts),
        "by_kind": {k: [sum(v), len(v)] for k, v in sorted(by_kind.items())},
        "no_verdict_texts": no_verdict,
        "no_verdict_quiet": quiet / no_verdict if no_verdict else float("nan"),
        "wrong": wrong,
        "weak": weak,
        "no_verdict_loud": loud,
    }


def dataset_accuracy(model: Any) -> float:
    """The README's figure: sign accuracy on the 100 dataset reference texts."""
    texts = st.dataset_texts()
    return st.accuracy(model.score_batch([t.text for t in texts]), [t.label for t in texts])


def main(argv: list[str] | None = None) -> int:
    """Score one weights file on a split and print (and optionally save) the figures."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--weights", type=Path, help="student .safetensors (default: committed)")
    parser.add_argument("--split", default="validation", choices=SPLITS)
    parser.add_argument("--json", type=Path, help="write the figures and errors here")
    parser.add_argument("--show-errors", action="store_true")
    parser.add_argument(
        "--asr-confusions", action="store_true", help="the validation clips' ASR confusions"
    )
    args = parser.parse_args(argv)
    import torch

    torch.set_num_threads(1)  # shares the machine with other jobs
    from voicereward.language.student import StudentModel

    if args.weights is not None and not args.weights.is_file():
        print(f"error: {args.weights} not found; pass a student .safetensors", file=sys.stderr)
        return 2
    model = StudentModel(weights_path=args.weights) if args.weights else StudentModel()
    if args.asr_confusions:
        rows, left_out = confusion_rows()
        args.split = "validation ASR confusions"
    else:
        rows, left_out = read_split(args.split), {}
    figures = measure(model, rows) | ({"left_out": left_out} if left_out else {})
    figures["dataset"] = dataset_accuracy(model)
    kinds = ", ".join(f"{k} {a}/{n}" for k, (a, n) in figures["by_kind"].items())
    print(
        f"{args.split}: sign {figures['sign_accuracy']:.3f} of {figures['verdict_texts']} "
        f"(wrong {len(figures['wrong'])}, weak |s|<0.5 {len(figures['weak'])}); "
        f"no-verdict |s|<0.5 {figures['no_verdict_quiet']:.3f} of {figures['no_verdict_texts']}; "
        f"dataset {figures['dataset']:.3f}\n  {kinds}"
    )
    if args.show_errors:
        for item in figures["wrong"]:
            print("  wrong", item)
        for item in figures["no_verdict_loud"]:
            print("  loud ", item)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(figures, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
