"""Figures of the committed intent head (issue 30): validation, the natural corpus's validation
verdicts, and, with ``--evaluation``, the frozen ``corpora/intents/evaluation.csv`` (read once,
with the chosen head, at the end; see README.md here).

Run from the repository root: ``nice -n 10 .venv/bin/python eval/results/intent/measure.py
[--evaluation]``; writes ``figures.json`` beside this file (``evaluation`` only when asked).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch

from voicereward.files import file_sha256, write_atomic
from voicereward.language.intent import INTENT_HEAD_PATH, IntentReader
from voicereward.language.training.intent import accuracy, load_split, natural_verdicts, split_path

OUT = Path(__file__).with_name("figures.json")


def figures(reader: IntentReader, rows: list) -> dict:
    """The accuracy figures of ``reader`` on labelled rows, and a listing of its misses."""
    found = reader.read([e.text for e in rows])
    result = accuracy(rows, found)
    result["misses"] = [
        {
            "text": e.text,
            "label": f"{e.intent}:{e.advice}" if e.advice else e.intent,
            "read": f"{p.intent}:{p.advice}" if p.advice else p.intent,
            "confidence": round(p.confidence, 3),
        }
        for e, p in zip(rows, found, strict=True)
        if p.intent != e.intent or (e.advice and p.advice != e.advice)
    ]
    return result


def timing(reader: IntentReader, texts: list[str], rounds: int = 3) -> dict:
    """Seconds per utterance, one at a time on one thread: the student's score alone, and
    score plus intent from one pass (the cost the intent adds)."""

    def per_text(call) -> float:
        best = float("inf")
        for _ in range(rounds):
            start = time.perf_counter()
            for text in texts:
                call([text])
            best = min(best, (time.perf_counter() - start) / len(texts))
        return round(best, 5)

    return {
        "texts": "validation.csv, one call per text, best of 3 rounds",
        "student_score_s": per_text(reader.student.score_batch),
        "score_and_intent_s": per_text(reader.score_and_read),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--evaluation", action="store_true", help="also read evaluation.csv")
    args = parser.parse_args()
    torch.set_num_threads(1)
    reader = IntentReader()
    previous = json.loads(OUT.read_text()) if OUT.is_file() else {}
    out = {
        "head_sha256": file_sha256(INTENT_HEAD_PATH),
        "validation": figures(reader, load_split("validation")),
        "natural_validation_verdicts": figures(reader, natural_verdicts("validation")),
    }
    if args.evaluation:
        out["evaluation"] = figures(reader, load_split("evaluation"))
        out["evaluation_sha256"] = file_sha256(split_path("evaluation"))
        out["timing"] = timing(reader, [e.text for e in load_split("validation")])
    elif "evaluation" in previous:  # keep the one evaluation reading
        out.update({k: previous[k] for k in previous if k.startswith(("evaluation", "timing"))})
    write_atomic(OUT, json.dumps(out, indent=1) + "\n")
    for name in ("validation", "natural_validation_verdicts", "evaluation"):
        if name in out:
            summary = {
                k: out[name][k]
                for k in (
                    "n",
                    "intent",
                    "direction",
                    "wrong_direction",
                    "joint",
                    "per_intent",
                    "per_direction",
                )
            }
            print(name, json.dumps(summary))


if __name__ == "__main__":
    main()
