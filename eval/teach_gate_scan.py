"""Development scan for the gate of feedback learners (seeds 1000+, never the study's 0-29):
the voice trainer's dataset clips heard once ungated with their calibrated confidence, the
gate applied at each threshold, the issue-29 clean-voice cell per learner
(eval/results/teach-gate/README.md).

    python eval/teach_gate_scan.py 0.94,0.8,0.6,0.0 shaping,tamer 12 [OUT_DIR]
"""

import json
import sys
import time
from pathlib import Path

from voicereward.corpora import load_dataset
from voicereward.experiments import teach
from voicereward.experiments.fingerprint import training_code_fingerprint
from voicereward.experiments.sources import FeedbackSource
from voicereward.reward.pipeline import shared_feedback
from voicereward.speech import tts
from voicereward.speech.audio import SAMPLE_RATE


def main() -> None:
    if len(sys.argv) < 4:
        raise SystemExit(__doc__)
    out = Path(sys.argv[4]) if len(sys.argv) > 4 else Path("/tmp/teach-gate-scan")
    out.mkdir(parents=True, exist_ok=True)
    records_path = out / "records.json"
    phrases = [(p.text, p.label) for p in load_dataset()]
    voices = list(tts.DEFAULT_VOICES)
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
    thresholds = [float(t) for t in sys.argv[1].split(",")]
    learners = sys.argv[2].split(",")
    seeds = range(1000, 1000 + int(sys.argv[3]))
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
