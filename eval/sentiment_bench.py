"""Sentiment benchmark: accuracy of each backend and of each training signal, and latency.

Accuracy is measured on two lists:

- the dataset's reference text (``corpora/feedback_phrases.csv``, 100 phrases, labels +-1;
  the issue's target is >= 98% sign accuracy), by source;
- the held-out list (``corpora/heldout_feedback.csv``: negations, idioms, corrections,
  retries, praise, criticism, the rest of the classroom list, and neutral utterances), by
  category. A +-1 text is right when the score has its sign; a neutral (0) text when
  ``|score| < NEUTRAL_MAX``.

Rows:

- ``minilm (shipped)``, ``vader``: the backends as :func:`voicereward.sentiment.load_sentiment`
  loads them;
- ablations: heads refitted here (same seed, same fitting as ``voicereward sentiment train``)
  on the all-signal training set restricted to some signals, to measure what each signal adds;
  ``... no negation features`` fits on the plain embedding only (the feature part
  ``n * e(rest), n`` set to zero), ``... split negated weights`` gives negated texts their own
  weights (:func:`feature_variant`). The shipped head's signals are
  :data:`voicereward.sentiment_train.DEFAULT_SIGNALS`; its row ``default (shipped signals)``
  should match ``minilm (shipped)`` when the committed head is up to date.

Latency: ``score()`` per text (one call per held-out text), p50/p95, and ``score_batch`` of the
whole held-out list per text, for each backend. Report the load average beside the figures.

Examples::

    python eval/sentiment_bench.py                       # everything (a few minutes on 2 cores)
    python eval/sentiment_bench.py --no-ablation         # backends and latency only
    python eval/sentiment_bench.py --cache /tmp/f.pt     # keep training features between runs
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

import torch  # noqa: E402

from voicereward import sentiment_train as st  # noqa: E402
from voicereward.sentiment import SentenceEncoder, load_sentiment, negation_features  # noqa: E402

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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--no-ablation", action="store_true", help="Skip the refitted heads.")
    parser.add_argument("--cache", default=None, help="File to keep training features in.")
    parser.add_argument("--seed", type=int, default=st.DEFAULT_SEED, help="Seed of the fits.")
    parser.add_argument("--json", default=None, help="Also write the results to this file.")
    args = parser.parse_args()

    dataset, heldout = st.dataset_texts(), st.load_heldout()
    evaluation = [t.text for t in dataset + heldout]
    rows = []
    for label, name in (("minilm (shipped)", None), ("vader", "vader")):
        scores = dict(zip(evaluation, load_sentiment(name).score_batch(evaluation), strict=True))
        rows.append({"name": label, **evaluate(scores, dataset, heldout)})
    if not args.no_ablation:
        rows += ablations(dataset, heldout, args.cache, args.seed)
    categories = sorted({t.category for t in heldout})
    print_table(rows, categories)
    for row in [r for r in rows if r["name"] in ("minilm (shipped)", "default (shipped signals)")]:
        print(f"\n{row['name']} wrong on the dataset: {row['dataset_wrong']}")
        print(f"{row['name']} wrong on held-out: {row['heldout_wrong']}")

    timings = {
        label: latency(name, [t.text for t in heldout])
        for label, name in (("minilm", None), ("vader", "vader"))
    }
    load = os.getloadavg()
    print(f"\nlatency (load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}):")
    for label, t in timings.items():
        print(
            f"  {label}: score() p50 {t['p50_ms']:.1f} ms, p95 {t['p95_ms']:.1f} ms; "
            f"score_batch {t['batch_ms_per_text']:.2f} ms per text"
        )
    if args.json:
        result = {"rows": rows, "latency": timings, "load_average": load}
        Path(args.json).write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main()
