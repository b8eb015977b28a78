"""A second, acoustic opinion for the gate (issue 28, deliverable 6): measured, not adopted here.

A small classifier of the feedback's sign (+1 / -1) over the Whisper encoder's output
(tiny.en, the default engine's own feature path: log-Mel of the clip padded by 0.3 s of
silence, zero-padded to the 10 s window, one ``encode``), pooled over the encoder frames that
hold the clip's own samples (mean and standard deviation; not the silence pads, not the
window's zero padding). Trained on synthesized clips only: the natural ``fit`` split's verdict
clips (no-verdict kinds are left out, not a third class), optionally with the dataset clips of
the gate's fit; its L2 penalty and pooling chosen by 5-fold cross-validation grouped by text on
those training clips alone.

Its probability of the text score's sign (``acoustic_agreement``) is then added to the gate's
inputs, and the committed signal set (``base+log_seconds``) is refitted with and without it
exactly as ``eval/natural_gate.py gate`` fits it (natural fit + dataset, verdict clips heard),
the threshold chosen by the corpus rule on natural validation. The clips the classifier was
trained on get out-of-fold predictions in the gate's fit (no in-sample stacking). The
validation split is used for nothing but the figures and the rule.

Never reads ``corpora/natural/evaluation.csv`` or its voices. Encoder features are cached in
``~/.cache/voicereward/acoustic/`` (one npz per engine fingerprint).

    OMP_NUM_THREADS=1 nice -n 10 .venv/bin/python eval/acoustic_opinion.py
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import natural_gate as ng  # noqa: E402

from voicereward.reward import calibration_fit, natural_fit  # noqa: E402
from voicereward.reward.calibration import fit_logistic  # noqa: E402

OUT = ng.RESULTS / "acoustic"
COMMITTED = ng.SIGNAL_SETS["base+log_seconds"]
"""The committed gate's signals (``voicereward/data/calibrator.json``)."""
L2_GRID = (1.0, 3.0, 10.0, 30.0, 100.0, 300.0, 1000.0, 3000.0)
POOLINGS = ("mean", "mean+std")
FOLDS = 5
FRAME_SECONDS = 0.02  # one encoder position: two 10 ms Mel frames


def say(line: str) -> None:
    ng.say(line)


# -- features -------------------------------------------------------------------------------


def cache_path(engine) -> Path:
    from voicereward.resources import cache_dir

    folder = cache_dir() / "acoustic"
    folder.mkdir(parents=True, exist_ok=True)
    return folder / f"encoder-{natural_fit.engine_fingerprint(engine)}.npz"


def load_cache(path: Path) -> dict[str, dict]:
    if not path.is_file():
        return {}
    data = np.load(path)
    return {
        str(k): {
            "mean": data["mean"][i],
            "std": data["std"][i],
            "frames": int(data["frames"][i]),
            "seconds": float(data["seconds"][i]),
            "encode_seconds": float(data["encode"][i]),
            "long": bool(data["long"][i]),
        }
        for i, k in enumerate(data["keys"])
    }


def save_cache(path: Path, known: dict[str, dict]) -> None:
    keys = sorted(known)
    tmp = path.with_suffix(".tmp.npz")
    np.savez(
        tmp,
        keys=np.array(keys),
        mean=np.stack([known[k]["mean"] for k in keys]).astype(np.float32),
        std=np.stack([known[k]["std"] for k in keys]).astype(np.float32),
        frames=np.array([known[k]["frames"] for k in keys]),
        seconds=np.array([known[k]["seconds"] for k in keys]),
        encode=np.array([known[k]["encode_seconds"] for k in keys]),
        long=np.array([known[k]["long"] for k in keys]),
    )
    tmp.replace(path)


def pool(encoded: np.ndarray, first: int, last: int) -> tuple[np.ndarray, np.ndarray]:
    """Mean and standard deviation of encoder positions ``first:last`` (the clip's own)."""
    frames = encoded[first:last]
    return frames.mean(axis=0), frames.std(axis=0)


def extract(engine, samples: np.ndarray) -> dict:
    """The pooled encoder output of one clip, as the engine's ``_recognise`` computes it."""
    from voicereward.speech.audio import pad_silence

    model = engine._model
    rate = model.feature_extractor.sampling_rate
    started = time.perf_counter()
    seconds = samples.size / rate
    padded_samples = pad_silence(samples, engine.pad_seconds) if engine.pad_seconds else samples
    features = model.feature_extractor(padded_samples)
    window = engine.window_frames
    long = features.shape[-1] > window
    if long:  # the engine decodes these with faster-whisper's 30 s window: encode that one
        window = 3000
        features = features[:, :window]
    padded = np.zeros((features.shape[0], window), dtype=np.float32)
    padded[:, : features.shape[-1]] = features
    t0 = time.perf_counter()
    encoded = np.asarray(model.encode(padded))[0]
    encode_seconds = time.perf_counter() - t0
    first = int(math.floor(engine.pad_seconds / FRAME_SECONDS))
    last = min(encoded.shape[0], int(math.ceil((engine.pad_seconds + seconds) / FRAME_SECONDS)))
    last = max(last, first + 1)
    mean, std = pool(encoded, first, last)
    return {
        "mean": mean.astype(np.float32),
        "std": std.astype(np.float32),
        "frames": last - first,
        "seconds": time.perf_counter() - started,
        "encode_seconds": encode_seconds,
        "long": long,
    }


def features_for(paths: list[Path]) -> tuple[dict[str, dict], list[str], dict]:
    """Pooled encoder features of every clip (cached), the clips' keys, timing of new ones."""
    from voicereward.speech.asr import load_engine
    from voicereward.speech.audio import load_audio

    engine = load_engine("whisper", cpu_threads=1)
    path = cache_path(engine)
    known = load_cache(path)
    keys, new = [], 0
    load_seconds = []
    for i, p in enumerate(paths):
        t0 = time.perf_counter()
        samples = load_audio(p)
        key = natural_fit.clip_key(samples)
        keys.append(key)
        if key in known:
            continue
        load_seconds.append(time.perf_counter() - t0)
        known[key] = extract(engine, samples)
        new += 1
        if new % 200 == 0:
            save_cache(path, known)
            say(f"  features: {i + 1}/{len(paths)} clips ({new} new)")
    if new:
        save_cache(path, known)
    say(f"features: {len(paths)} clips, {new} extracted now, cache {path}")
    return (
        known,
        keys,
        {
            "new": new,
            "load_seconds": load_seconds,
            "cache": str(path),
            "engine": natural_fit.engine_fingerprint(engine),
        },
    )


def pooling_cost(known: dict[str, dict], reps: int = 2000) -> dict:
    """What the pipeline would add per clip: pooling the encoder output it already has
    (a (500, 384) array, a typical clip's frames) and the standardised dot product."""
    rng = np.random.default_rng(0)
    encoded = rng.standard_normal((500, 384)).astype(np.float32)
    frames = int(np.median([v["frames"] for v in known.values()]))
    w = rng.standard_normal(768)
    mu, sd = rng.standard_normal(768), np.abs(rng.standard_normal(768)) + 1
    t0 = time.perf_counter()
    for _ in range(reps):
        m, s = pool(encoded, 15, 15 + frames)
        x = np.concatenate([m, s])
        logit = float(((x - mu) / sd) @ w)
        _ = 1.0 / (1.0 + math.exp(-max(-50.0, min(50.0, logit))))
    return {"frames": frames, "ms_per_clip": (time.perf_counter() - t0) / reps * 1000}


# -- the classifier -------------------------------------------------------------------------


def matrix(known, keys, pooling: str) -> np.ndarray:
    if pooling == "mean":
        return np.stack([known[k]["mean"] for k in keys]).astype(np.float64)
    return np.stack([np.concatenate([known[k]["mean"], known[k]["std"]]) for k in keys]).astype(
        np.float64
    )


class SignClassifier:
    """Standardised L2 logistic regression: P(sign = +1) from pooled encoder features."""

    def __init__(self, x: np.ndarray, y: np.ndarray, l2: float) -> None:
        self.mean, self.scale = x.mean(axis=0), x.std(axis=0)
        self.scale[self.scale < 1e-6] = 1.0
        self.w, self.b = fit_logistic((x - self.mean) / self.scale, (y > 0).astype(float), l2)

    def p_plus(self, x: np.ndarray) -> np.ndarray:
        z = ((x - self.mean) / self.scale) @ self.w + self.b
        return 1.0 / (1.0 + np.exp(-np.clip(z, -50, 50)))


def folds_by_text(texts: list[str]) -> np.ndarray:
    """A fold (0..FOLDS-1) per clip, every text's clips in one fold (seeded)."""
    unique = sorted(set(texts))
    order = np.random.default_rng(28).permutation(len(unique))
    fold_of = {unique[j]: i % FOLDS for i, j in enumerate(order)}
    return np.array([fold_of[t] for t in texts])


def out_of_fold(x, y, folds, l2) -> np.ndarray:
    p = np.zeros(len(y))
    for f in range(FOLDS):
        test = folds == f
        p[test] = SignClassifier(x[~test], y[~test], l2).p_plus(x[test])
    return p


def log_loss(p, y) -> float:
    p = np.clip(p, 1e-6, 1 - 1e-6)
    t = (y > 0).astype(float)
    return float(-np.mean(t * np.log(p) + (1 - t) * np.log(1 - p)))


def choose_classifier(known, keys, y, texts) -> dict:
    """Pooling and L2 by grouped 5-fold CV log-loss on the training clips only."""
    folds = folds_by_text(texts)
    grid = []
    for pooling in POOLINGS:
        x = matrix(known, keys, pooling)
        for l2 in L2_GRID:
            p = out_of_fold(x, y, folds, l2)
            grid.append(
                {
                    "pooling": pooling,
                    "l2": l2,
                    "cv_log_loss": log_loss(p, y),
                    "cv_accuracy": float(np.mean((p > 0.5) == (y > 0))),
                }
            )
    best = min(grid, key=lambda g: g["cv_log_loss"])
    x = matrix(known, keys, best["pooling"])
    oof = out_of_fold(x, y, folds, best["l2"])
    model = SignClassifier(x, y, best["l2"])
    return {"grid": grid, "best": best, "model": model, "oof": oof, "folds": folds}


# -- records and the gate -------------------------------------------------------------------


def agreement(p_plus: float, score: float | None) -> float:
    """The classifier's probability of the text score's sign (0.5 for a zero score)."""
    if score is None or score == 0:
        return 0.5
    return p_plus if score > 0 else 1.0 - p_plus


def sign_figures(records, p) -> dict:
    """The acoustic classifier's sign accuracy on the verdict clips, its agreement with the
    text's sign (clips with a score), and the text's accuracy where they agree / disagree."""
    out = {}
    for condition in ("clean", "snr10"):
        idx = [i for i, r in enumerate(records) if r["condition"] == condition and r["label"] != 0]
        acc = np.mean([(p[i] > 0.5) == (records[i]["label"] > 0) for i in idx])
        scored = [i for i in idx if records[i]["score"] not in (None, 0)]
        agree = [i for i in scored if (p[i] > 0.5) == (records[i]["score"] > 0)]
        disagree = [i for i in scored if i not in set(agree)]
        text_wrong = [i for i in scored if records[i]["wrong"]]
        out[condition] = {
            "n": len(idx),
            "acoustic_accuracy": float(acc),
            "text_accuracy_scored": float(np.mean([records[i]["right"] for i in scored])),
            "agreement_with_text": len(agree) / max(len(scored), 1),
            "text_right_when_agree": float(np.mean([records[i]["right"] for i in agree]))
            if agree
            else None,
            "text_right_when_disagree": float(np.mean([records[i]["right"] for i in disagree]))
            if disagree
            else None,
            "acoustic_right_when_text_wrong": float(
                np.mean([(p[i] > 0.5) == (records[i]["label"] > 0) for i in text_wrong])
            )
            if text_wrong
            else None,
            "n_text_wrong": len(text_wrong),
        }
    return out


def rule_choice(rows: list[dict]) -> dict | None:
    """The corpus rule, as ``eval/natural_gate.py gate`` applies it."""
    met = [r for r in rows if r["rule_met"]]
    if not met:
        return None
    best = max(r["clean_coverage"] for r in met)
    tied = [r for r in met if r["clean_coverage"] >= best - 0.01]
    return max(tied, key=lambda r: (r["snr10_coverage"], r["clean_coverage"]))


def fit_and_threshold(name, records, signals, sentiment) -> dict:
    model = calibration_fit.fit_calibrator(
        [r for s in calibration_fit.FIT_SETS for r in records[s]],
        signals,
        "whisper:tiny.en",
        sentiment,
    )

    def confidence(r):
        return model.probability(r["signals"]) if r["heard"] else None

    threshold = natural_fit.choose_threshold(
        records["natural_validation"], records["dataset"], confidence
    )
    row = ng.gate_row(name, model, threshold if threshold is not None else 1.0, records)
    row["rule_met"] = threshold is not None
    row["coefficients"] = dict(zip(model.signals, model.coefficients, strict=True))
    row["intercept"] = model.intercept
    by = row["summary"]["validation"]["by_condition"]
    row["clean_always_wrong"] = by["clean"]["always"]["wrong_sign_rate"]
    row["snr10_always_wrong"] = by["snr10"]["always"]["wrong_sign_rate"]
    # confidences now (the acoustic signal of the next variant overwrites the records')
    row["_conf"] = {
        s: np.array([np.nan if (p := confidence(r)) is None else p for r in records[s]])
        for s in ("natural_validation", "dataset")
    }
    return row


BOOTSTRAP = 2000


def bootstrap(rows: list[dict], records: dict) -> dict:
    """Paired bootstrap over the validation texts (every voice and condition of a text
    together; the dataset check fixed): each candidate's threshold re-chosen by the rule on
    each resample, then its clean / 10 dB coverage; how often each acoustic candidate's clean
    coverage exceeds the committed set's, and by more than the rule's 1 point."""
    val, ds = records["natural_validation"], records["dataset"]
    thresholds = np.array(natural_fit.THRESHOLDS)
    texts = sorted({r["text"] for r in val})
    text_idx = np.array([texts.index(r["text"]) for r in val])
    score_ok = np.array([r["score"] is not None for r in val])
    wrong = np.array([bool(r["wrong"]) for r in val])
    verdict = np.array([r["label"] != 0 for r in val])
    cond = {
        c: np.array([r["condition"] == c for r in val]) & verdict
        for c in natural_fit.VALIDATION_MAX_WRONG
    }
    ds_ok = np.array([r["score"] is not None for r in ds])
    ds_wrong = np.array([bool(r["wrong"]) for r in ds])

    def answered(conf, ok):
        return ok[None, :] & (np.isnan(conf)[None, :] | (conf[None, :] >= thresholds[:, None]))

    prepared = []
    for row in rows:
        a = answered(row["_conf"]["natural_validation"], score_ok).astype(float)
        ad = answered(row["_conf"]["dataset"], ds_ok)
        ds_fine = (ad & ds_wrong[None, :]).sum(axis=1) / len(ds) <= natural_fit.DATASET_MAX_WRONG
        prepared.append((a, a * wrong[None, :], ds_fine))

    def figures_for(weights):
        out = []
        for a, aw, ds_fine in prepared:
            ok = ds_fine.copy()
            cov = {}
            for c, limit in natural_fit.VALIDATION_MAX_WRONG.items():
                w = weights * cond[c]
                total = w.sum()
                ok &= (aw @ w) / total <= limit + 1e-12
                cov[c] = (a @ w) / total
            t = int(np.argmax(ok)) if ok.any() else None
            out.append({c: (cov[c][t] if t is not None else np.nan) for c in cov} | {"t": t})
        return out

    point = figures_for(np.ones(len(val)))
    rng = np.random.default_rng(28)
    draws = []
    for _ in range(BOOTSTRAP):
        counts = np.bincount(rng.integers(0, len(texts), len(texts)), minlength=len(texts))
        draws.append(figures_for(counts[text_idx].astype(float)))
    result = {
        "resamples": BOOTSTRAP,
        "unit": f"validation texts ({len(texts)})",
        "point_check": [
            {
                "threshold": thresholds[p["t"]] if p["t"] is not None else None,
                "clean": p["clean"],
                "snr10": p["snr10"],
            }
            for p in point
        ],
        "versus_committed": {},
    }
    for j, row in enumerate(rows[1:], start=1):
        d_clean = np.array([d[j]["clean"] - d[0]["clean"] for d in draws])
        d_snr = np.array([d[j]["snr10"] - d[0]["snr10"] for d in draws])
        keep = ~np.isnan(d_clean)
        d_clean, d_snr = d_clean[keep], d_snr[keep]
        result["versus_committed"][row["candidate"]] = {
            "clean_diff_mean": float(d_clean.mean()),
            "clean_diff_5_95": [
                float(np.percentile(d_clean, 5)),
                float(np.percentile(d_clean, 95)),
            ],
            "share_clean_higher": float(np.mean(d_clean > 0)),
            "share_clean_higher_by_over_1_point": float(np.mean(d_clean > 0.01)),
            "share_clean_lower": float(np.mean(d_clean < 0)),
            "snr10_diff_mean": float(d_snr.mean()),
            "snr10_diff_5_95": [float(np.percentile(d_snr, 5)), float(np.percentile(d_snr, 95))],
        }
    return result


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(OUT))
    args = parser.parse_args(argv)
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:
        pass
    started = time.perf_counter()
    sets = calibration_fit.gate_clip_sets(ng.CLIPS)
    for name, clips in sets.items():
        voices = {c.voice for c in clips}
        assert not voices & {"piper:joe", "en-us+m7"}, (name, voices)
        say(f"{name}: {len(clips)} clips, voices {sorted(voices)}")
    every = [c.path for clips in sets.values() for c in clips]
    known, keys, extraction = features_for(every)
    clip_keys, at = {}, 0
    for name, clips in sets.items():
        clip_keys[name] = keys[at : at + len(clips)]
        at += len(clips)

    feedback = ng.feedback_for("default")
    sentiment = feedback.sentiment.name
    t0 = time.perf_counter()
    records = {
        name: calibration_fit.run_clips(feedback, clips, name) for name, clips in sets.items()
    }
    say(f"records (cached transcripts, re-scored): {time.perf_counter() - t0:.0f} s")
    for name in records:
        for r, k in zip(records[name], clip_keys[name], strict=True):
            r["key"] = k

    variants = {
        "acoustic (classifier on natural fit)": ("natural_fit",),
        "acoustic (classifier on natural fit + dataset)": ("natural_fit", "dataset"),
    }
    rows = [fit_and_threshold("base+log_seconds (committed set)", records, COMMITTED, sentiment)]
    classifiers = {}
    for vname, train_sets in variants.items():
        train = [r for s in train_sets for r in records[s] if r["label"] != 0]
        tkeys = [r["key"] for r in train]
        y = np.array([r["label"] for r in train])
        chosen = choose_classifier(known, tkeys, y, [r["text"] for r in train])
        best = chosen["best"]
        say(f"{vname}: {len(train)} training clips, CV: {best}")
        model, pooling = chosen["model"], best["pooling"]
        oof = dict(zip(map(id, train), chosen["oof"], strict=True))
        p_of = {}
        for rs in records.values():
            x = matrix(known, [r["key"] for r in rs], pooling)
            full = model.p_plus(x)
            for r, pf in zip(rs, full, strict=True):
                # clips the classifier saw: their out-of-fold prediction
                p_of[id(r)] = oof.get(id(r), pf)
        for rs in records.values():
            for r in rs:
                if r["signals"] is not None:
                    r["signals"]["acoustic_agreement"] = agreement(p_of[id(r)], r["score"])
        val = records["natural_validation"]
        ds = records["dataset"]
        fit_nat = records["natural_fit"]
        classifiers[vname] = {
            "train_sets": list(train_sets),
            "train_clips": len(train),
            "cv": chosen["grid"],
            "chosen": best,
            "validation": sign_figures(val, [p_of[id(r)] for r in val]),
            "dataset": sign_figures(ds, [p_of[id(r)] for r in ds]),
            "dataset_note": "out-of-fold" if "dataset" in train_sets else "out-of-sample",
            "natural_fit_oof": sign_figures(fit_nat, [p_of[id(r)] for r in fit_nat]),
        }
        rows.append(
            fit_and_threshold(
                f"base+log_seconds+acoustic_agreement, {vname}",
                records,
                (*COMMITTED, "acoustic_agreement"),
                sentiment,
            )
        )
        rows[-1]["variant"] = vname
    chosen_row = rule_choice(rows)
    say(f"chosen by the rule: {chosen_row['candidate'] if chosen_row else None}")
    t0 = time.perf_counter()
    boot = bootstrap(rows, records)
    say(f"bootstrap: {time.perf_counter() - t0:.0f} s; {json.dumps(boot)}")
    pairwise = {
        r["candidate"]: {
            "clean_points_over_committed": 100 * (r["clean_coverage"] - rows[0]["clean_coverage"]),
            "snr10_points_over_committed": 100 * (r["snr10_coverage"] - rows[0]["snr10_coverage"]),
            "clean_clips_over_committed": round(
                rows[0]["summary"]["validation"]["by_condition"]["clean"]["gated"]["n"]
                * (r["clean_coverage"] - rows[0]["clean_coverage"])
            ),
        }
        for r in rows[1:]
    }

    long_clips = sum(known[k]["long"] for k in keys)
    new_seconds = [known[k]["seconds"] for k in keys]
    timing = {
        "note": "measured under load on the shared 2-core machine, 1 thread, nice 10; features "
        "of clips extracted in earlier runs keep their own times (the cache)",
        "extraction_ms_median": 1000 * float(np.median(new_seconds)),
        "extraction_ms_mean": 1000 * float(np.mean(new_seconds)),
        "encode_ms_median": 1000 * float(np.median([known[k]["encode_seconds"] for k in keys])),
        "load_audio_ms_median_new": 1000 * float(np.median(extraction["load_seconds"]))
        if extraction["load_seconds"]
        else None,
        "pipeline_addition": pooling_cost(known),
        "clips_over_window": int(long_clips),
    }
    say(f"timing: {timing}")
    result = {
        "what": "issue 28 deliverable 6: the acoustic opinion (eval/acoustic_opinion.py)",
        "sentiment_files": natural_fit.sentiment_files(),
        "sentiment_model": sentiment,
        "clips": {name: len(c) for name, c in sets.items()},
        "features": {
            "engine": "whisper:tiny.en default settings (fingerprint "
            f"{extraction['engine']}), encoder output (1, 500, 384) of the 10 s window",
            "pooled_over": "encoder positions of the clip's own samples (0.3 s pads and the "
            "window's zero padding excluded)",
            "cache": extraction["cache"],
            "extracted_this_run": extraction["new"],
        },
        "classifiers": classifiers,
        "gate_rows": [{k: v for k, v in r.items() if k not in ("summary", "_conf")} for r in rows],
        "pairwise_versus_committed": pairwise,
        "bootstrap": boot,
        "gate_summaries": {r["candidate"]: r["summary"] for r in rows},
        "chosen_by_rule": chosen_row["candidate"] if chosen_row else None,
        "timing": timing,
        "seconds": round(time.perf_counter() - started, 1),
    }
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "acoustic.json").write_text(json.dumps(result, indent=1, default=float) + "\n")
    print(
        "| candidate | threshold | clean cov. / wrong | 10 dB cov. / wrong | dataset cov. / "
        "wrong (clean cov.) | ECE |"
    )
    print("|---|---|---|---|---|---|")
    for r in rows:
        met = "" if r["rule_met"] else " (rule not met)"
        print(
            f"| {r['candidate']}{met} | {r['threshold']:.2f} | {r['clean_coverage']:.1%} / "
            f"{r['clean_wrong']:.1%} | {r['snr10_coverage']:.1%} / {r['snr10_wrong']:.1%} | "
            f"{r['dataset_coverage']:.1%} / {r['dataset_wrong']:.1%} "
            f"({r['dataset_clean_coverage']:.1%}) | {r['ece']:.3f} |"
        )
    for vname, c in classifiers.items():
        print(vname, json.dumps(c["chosen"]))
        for cond, f in c["validation"].items():
            print("  validation", cond, json.dumps(f))
        for cond, f in c["dataset"].items():
            print("  dataset", cond, json.dumps(f))
    say(f"wrote {out / 'acoustic.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
