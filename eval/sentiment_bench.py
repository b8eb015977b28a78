"""Sentiment benchmark: each backend on each evaluation list and surface form; speed, memory.

Lists (frozen before the default model was trained; none of their texts, nor any text holding
one of their multi-word phrases, is in its training data):

- ``dataset``: the 100 phrases' reference texts (labels +-1; target >= 98%, paper 96%);
- ``heldout``: ``corpora/heldout_feedback.csv`` (negations, idioms, corrections, retries,
  praise, criticism, the rest of the classroom list, neutral utterances);
- ``task_feedback``: ``corpora/task_feedback_eval.csv``, 188 hand-written utterances a person
  says to a table-carrying robot.

A +-1 text is right when the score has its sign; a neutral (0) text when
``|score| < NEUTRAL_MAX``. Every list is scored in four surface forms: ``reference`` (lower
case, no punctuation), ``as written``, ``asr`` (capitalised, full stop: as Whisper writes it)
and ``filler`` ("Uh, ..."); "sign changes" counts texts whose sign differs between forms.

Backends (``--backends``): ``student`` (the default), ``minilm`` (the earlier frozen-encoder
head), ``vader``, ``llm`` (Gemma 3 270M few-shot; needs the llm extra). Each runs in its own
process, so its load time and resident memory are its own. Latency: ``score()`` per text
(p50/p95) on 60 held-out texts, and ``score_batch`` per text. ``--ablation`` also refits the
``minilm`` head on subsets of its training signals (the earlier study). Report the load average
beside the figures.

Only the number of errors per list is printed unless ``--show-errors`` is given: whoever
revises the generator should look at the development lists' errors, not these (the
``--json`` file keeps the texts).

Examples::

    python eval/sentiment_bench.py                           # student, minilm, vader
    python eval/sentiment_bench.py --backends student,llm --json out.json
"""

from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

import torch  # noqa: E402

from voicereward.language import load_sentiment  # noqa: E402
from voicereward.language.base import SentenceEncoder, negation_features  # noqa: E402
from voicereward.language.training import head as st  # noqa: E402
from voicereward.language.training.student import evaluation_lists  # noqa: E402

ABLATIONS: list[tuple[str, tuple[str, ...], str]] = [
    ("lexicon only", ("lexicon",), "negation"),
    ("lexicon + neutral", ("lexicon", "neutral"), "negation"),
    ("default - frames", ("lexicon", "negation", "neutral"), "negation"),
    ("default - negation", ("lexicon", "frames", "neutral"), "negation"),
    ("default - neutral", ("lexicon", "frames", "negation"), "negation"),
    ("default (shipped signals)", st.DEFAULT_SIGNALS, "negation"),
    ("default + multiword", (*st.DEFAULT_SIGNALS, "multiword"), "negation"),
    ("default + exhortation", (*st.DEFAULT_SIGNALS, "exhortation"), "negation"),
    ("all signals", st.SIGNALS, "negation"),
    ("default, no negation features", st.DEFAULT_SIGNALS, "plain"),
    ("default, split negated weights", st.DEFAULT_SIGNALS, "split"),
]


def feature_variant(features, width: int, variant: str):
    """The head's input for an ablation variant of the shipped ``[e, n * e(rest), n]``.

    ``plain``: the embedding only (the negation part zeroed); ``split``: negated and other
    texts get separate weights on their own embedding, ``[(1 - n) e, n e, n e(rest), n]``.
    """
    if variant == "negation":
        return features
    if variant == "plain":
        plain = features.clone()
        plain[:, width:] = 0
        return plain
    embedding, negated = features[:, :width], features[:, -1:]
    return torch.cat([(1 - negated) * embedding, negated * embedding, features[:, width:]], 1)


def evaluate(scores: dict[str, float], dataset, heldout) -> dict:
    """Accuracy on the dataset (by source) and on the held-out list (by category)."""
    data, held = st.accuracy_report(scores, dataset), st.accuracy_report(scores, heldout)
    return {
        "dataset": data["all"],
        "dataset_by_source": data["by_category"],
        "heldout": held["all"],
        "heldout_by_category": held["by_category"],
        "dataset_wrong": [t.text for t in dataset if not st.is_correct(scores[t.text], t.label)],
        "heldout_wrong": [t.text for t in heldout if not st.is_correct(scores[t.text], t.label)],
    }


def training_features(encoder: SentenceEncoder, texts: list[str], cache: str | None):
    """Features of ``texts``; with ``cache``, rows already computed for a text are reused."""
    saved = torch.load(cache) if cache and os.path.exists(cache) else {}
    missing = [t for t in texts if t not in saved]
    if missing:
        saved.update(zip(missing, negation_features(encoder.embed, missing), strict=True))
        if cache:
            torch.save(saved, cache)
    return torch.stack([saved[t] for t in texts])


def ablations(dataset, heldout, cache: str | None, seed: int) -> list[dict]:
    """Refit the head on subsets of the all-signal training set; evaluate each."""
    training = st.build_training_set(st.SIGNALS, seed=seed)
    texts = [e.text for e in training.examples]
    encoder = SentenceEncoder()
    started = time.perf_counter()
    features = training_features(encoder, texts, cache)
    print(f"training features: {len(texts)} texts in {time.perf_counter() - started:.0f} s")
    evaluation = [t.text for t in dataset + heldout]
    eval_features = negation_features(encoder.embed, evaluation)
    width = encoder.dimension
    rows = []
    for name, signals, variant in ABLATIONS:
        rows_of = [i for i, e in enumerate(training.examples) if e.signal in signals]
        train_x = feature_variant(features[rows_of], width, variant)
        test_x = feature_variant(eval_features, width, variant)
        labels = [training.examples[i].label for i in rows_of]
        weight, bias = st.fit_head(train_x, labels, seed=seed)
        scores = dict(zip(evaluation, st.head_predict(weight, bias, test_x), strict=True))
        rows.append({"name": name, "examples": len(rows_of), **evaluate(scores, dataset, heldout)})
    return rows


def latency(name: str | None, texts: list[str]) -> dict:
    """Per-text ``score`` latency (p50/p95, ms) and per-text ``score_batch`` time (ms)."""
    model = load_sentiment(name)
    model.score(texts[0])  # warm-up
    times = []
    for text in texts:
        started = time.perf_counter()
        model.score(text)
        times.append((time.perf_counter() - started) * 1000)
    started = time.perf_counter()
    model.score_batch(texts)
    batch_ms = (time.perf_counter() - started) * 1000 / len(texts)
    times.sort()
    return {
        "p50_ms": statistics.median(times),
        "p95_ms": times[int(0.95 * (len(times) - 1))],
        "batch_ms_per_text": batch_ms,
    }


def print_table(rows: list[dict], categories: list[str]) -> None:
    """A markdown table: dataset and held-out accuracy, then per held-out category."""
    header = ["model / signals", "dataset", "held-out", *categories]
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header))
    for row in rows:
        cells = [row["name"], f"{row['dataset']:.2f}", f"{row['heldout']:.3f}"]
        cells += [f"{row['heldout_by_category'][c]:.2f}" for c in categories]
        print("| " + " | ".join(cells) + " |")


SURFACE_FORMS = {
    "reference": lambda t: re.sub(r"[^\w' ]", "", t.lower()),
    "as written": lambda t: t,
    "asr": lambda t: t[:1].upper() + t[1:] + ".",
    "filler": lambda t: "Uh, " + t,
}
BACKENDS = ("student", "minilm", "vader", "llm", "llm:smollm2-135m")


def rss_mb() -> float:
    """Resident memory of this process now (MB)."""
    with open("/proc/self/statm") as handle:
        return int(handle.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 1e6


def measure_backend(name: str, forms: list[str] | None = None) -> dict:
    """One backend: load time and memory, accuracy per list and surface form, latency."""
    forms = forms or list(SURFACE_FORMS)
    before = rss_mb()
    started = time.perf_counter()
    model = load_sentiment(name)
    load_s = time.perf_counter() - started
    lists = evaluation_lists()
    result = {
        "backend": name,
        "load_s": load_s,
        "rss_mb": rss_mb(),
        "rss_added_mb": rss_mb() - before,
        "forms": forms,
    }
    sign_changes = 0
    for list_name, texts in lists.items():
        per_form = {}
        for form_name in forms:
            scores = model.score_batch([SURFACE_FORMS[form_name](t.text) for t in texts])
            per_form[form_name] = scores
            result[f"{list_name}/{form_name}"] = st.accuracy(scores, [t.label for t in texts])
        reference = per_form[forms[0]]
        changed = [
            texts[i].text
            for values in per_form.values()
            for i, value in enumerate(values)
            if (value > 0) != (reference[i] > 0) or (value < 0) != (reference[i] < 0)
        ]
        sign_changes += len(changed)
        result[f"{list_name}/wrong"] = [
            f"{t.text} ({s:+.2f})"
            for t, s in zip(texts, per_form[forms[0]], strict=True)
            if not st.is_correct(s, t.label)
        ]
        if texts[0].category:
            report = st.accuracy_report(
                dict(zip([t.text for t in texts], per_form[forms[0]], strict=True)), texts
            )
            result[f"{list_name}/by_category"] = report["by_category"]
    result["sign_changes_between_forms"] = sign_changes
    result.update(latency(name, [t.text for t in lists["heldout"]][:60]))
    return result


def print_backends(rows: list[dict]) -> None:
    """Markdown: accuracy per list and form, invariance, speed and memory per backend."""
    lists = list(evaluation_lists())
    forms = [f for f in SURFACE_FORMS if all(f in row["forms"] for row in rows)]
    header = ["backend"] + [f"{n} ({f})" for n in lists for f in forms]
    header += ["sign changes", "p50 ms", "batch ms/text", "load s", "RSS MB"]
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header))
    for row in rows:
        cells = [row["backend"]]
        cells += [f"{row[f'{n}/{f}']:.3f}" for n in lists for f in forms]
        cells += [
            str(row["sign_changes_between_forms"]),
            f"{row['p50_ms']:.1f}",
            f"{row['batch_ms_per_text']:.1f}",
            f"{row['load_s']:.1f}",
            f"{row['rss_mb']:.0f}",
        ]
        print("| " + " | ".join(cells) + " |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--backends",
        default="student,minilm,vader",
        help=f"Comma-separated backends out of {', '.join(BACKENDS)} (llm is slow to load).",
    )
    parser.add_argument(
        "--forms",
        default=",".join(SURFACE_FORMS),
        help="Comma-separated surface forms to score, the first one the reference of the sign "
        f"changes and the error lists (default: all of {', '.join(SURFACE_FORMS)}).",
    )
    parser.add_argument("--one", default=None, help=argparse.SUPPRESS)  # a child process
    parser.add_argument(
        "--ablation", action="store_true", help="Also refit the minilm head's ablations."
    )
    parser.add_argument("--cache", default=None, help="File to keep training features in.")
    parser.add_argument("--seed", type=int, default=st.DEFAULT_SEED, help="Seed of the fits.")
    parser.add_argument("--json", default=None, help="Also write the results to this file.")
    parser.add_argument(
        "--show-errors",
        action="store_true",
        help="Print the texts each backend gets wrong on the evaluation lists (not only their "
        "number); do not revise the generator against them.",
    )
    args = parser.parse_args()
    forms = args.forms.split(",")
    unknown = sorted(set(forms) - set(SURFACE_FORMS))
    if unknown:
        parser.error(f"unknown surface forms {unknown}; choose from {', '.join(SURFACE_FORMS)}")
    if args.one:
        print(json.dumps(measure_backend(args.one, forms)))
        return

    # Each backend in its own process, so that its load time and memory are its own.
    rows = []
    for name in args.backends.split(","):
        child = subprocess.run(
            [sys.executable, __file__, "--one", name, "--forms", args.forms],
            capture_output=True,
            text=True,
            check=True,
        )
        rows.append(json.loads(child.stdout.strip().splitlines()[-1]))
    print_backends(rows)
    for row in rows:
        for list_name in evaluation_lists():
            wrong = row[f"{list_name}/wrong"]
            shown = f": {wrong}" if args.show_errors else ""
            print(f"\n{row['backend']} wrong on {list_name}: {len(wrong)}{shown}")
    load = os.getloadavg()
    print(f"\nload average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
    result = {"backends": rows, "load_average": load}
    if args.ablation:
        dataset, heldout = st.dataset_texts(), st.load_heldout()
        result["ablation"] = ablations(dataset, heldout, args.cache, args.seed)
        print_table(result["ablation"], sorted({t.category for t in heldout}))
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main()
