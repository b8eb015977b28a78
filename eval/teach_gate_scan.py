"""Development scan for the gate of feedback learners (seeds 1000+, never the study's 0-29):
the voice trainer's dataset clips heard once ungated with their calibrated confidence, the
gate applied at each threshold, the issue-29 clean-voice cell per learner
(eval/results/teach-gate/README.md).

``--held-out``: the same measurement where nothing was fitted or chosen: the trainer speaks
the natural corpus's frozen evaluation verdict texts in its evaluation voices (``piper:joe``,
``en-us+m7``), on the study's seeds 0..N-1 (a measurement, nothing chosen on it).

    python eval/teach_gate_scan.py 0.94,0.8,0.6,0.0 shaping,tamer 12 [--out DIR]
    python eval/teach_gate_scan.py 0.94,0.8 shaping 30 --held-out --out DIR
"""

import argparse
import json
import time
from pathlib import Path

from voicereward.corpora import NATURAL_VOICES, load_dataset, load_natural
from voicereward.experiments import teach
from voicereward.experiments.fingerprint import training_code_fingerprint
from voicereward.experiments.sources import FeedbackSource
from voicereward.reward.pipeline import shared_feedback
from voicereward.speech import tts
from voicereward.speech.audio import SAMPLE_RATE


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("thresholds", help="comma-separated gate thresholds")
    parser.add_argument("learners", help="comma-separated learners (shaping, tamer)")
    parser.add_argument("runs", type=int, help="runs per cell")
    parser.add_argument("--out", type=Path, default=Path("/tmp/teach-gate-scan"))
    parser.add_argument("--held-out", action="store_true")
    args = parser.parse_args()
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    records_path = out / "records.json"
    if args.held_out:
        phrases = [(u.text, u.sign) for u in load_natural("evaluation") if u.sign != 0]
        voices = list(NATURAL_VOICES["evaluation"])
        seeds = range(args.runs)
    else:
        phrases = [(p.text, p.label) for p in load_dataset()]
        voices = list(tts.DEFAULT_VOICES)
        seeds = range(1000, 1000 + args.runs)
    if records_path.is_file():
        records = json.loads(records_path.read_text())
    else:
        listen = shared_feedback(min_confidence=None)
        records = {}
        for voice in voices:
            for text, _ in phrases:
                f = listen(tts.synthesize(text, voice), SAMPLE_RATE)
                records[f"{voice}\t{text}"] = [f.reward, f.confidence]
        records_path.write_text(json.dumps(records))
    print("records", len(records), flush=True)
    labels = dict(phrases)
    thresholds = [float(t) for t in args.thresholds.split(",")]
    learners = args.learners.split(",")
    code = training_code_fingerprint()
    results = {}
    for t in thresholds:
        values = {
            k: (r if r is not None and c is not None and c >= t else None)
            for k, (r, c) in records.items()
        }
        answered = [k for k, v in values.items() if v is not None]
        wrong = sum((values[k] > 0) != (labels[k.split("\t", 1)[1]] > 0) for k in answered)
        src = FeedbackSource("voice", phrases, voices, values, {"scan": t})
        for learner in learners:
            cell = teach.TeachCell(learner, "none", "voice", budget=150)
            job = teach.TeachJob(
                [(cell, s, f"{t}-{s}") for s in seeds], teach.TeachConfig(), {"voice": src}, code
            )
            start = time.time()
            recs = teach.train_teach_job(job)
            fb = [r.summary.get("first_converged_feedbacks") for r in recs]
            conv = [r.converged for r in recs]
            results[f"{t}/{learner}"] = {
                "answered": len(answered) / len(values),
                "wrong_of_answered": wrong / max(1, len(answered)),
                "feedbacks": fb,
                "converged_end": conv,
            }
            print(
                t,
                learner,
                f"answered {len(answered) / len(values):.2f} wrong {wrong}/{len(answered)}",
                "fb",
                fb,
                f"{time.time() - start:.0f}s",
                flush=True,
            )
            (out / "scan.json").write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
