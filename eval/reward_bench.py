"""to_reward benchmark: latency per utterance, batched throughput, peak RSS.

Speech is the dataset spoken by espeak-ng voices (1-2 s clips), so the run is reproducible and
offline. It measures the default :class:`voicereward.reward.pipeline.VoiceFeedback` (the same object
``to_reward`` uses):

- load time of the models;
- per-utterance wall-clock latency of one call (p50/p95) and its process CPU time, which is
  less distorted when other jobs share the cores; the calibrated confidence gate's extra work
  (n-best sentiment, phoneme distance, SNR) is inside it;
- throughput in utterances per second through :meth:`VoiceFeedback.batch` at several sizes;
- peak resident memory of the process (``ru_maxrss``).

Examples::

    python eval/reward_bench.py --phrases 20             # quick
    python eval/reward_bench.py --json out.json          # all 100 phrases, one voice
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from voicereward.corpora import load_dataset  # noqa: E402
from voicereward.reward.pipeline import VoiceFeedback  # noqa: E402
from voicereward.speech.audio import SAMPLE_RATE  # noqa: E402
from voicereward.speech.tts import synthesize  # noqa: E402


def percentile(values: list[float], q: float) -> float:
    """The q-th percentile (0-100) by linear interpolation."""
    ordered = sorted(values)
    position = (len(ordered) - 1) * q / 100
    low = int(position)
    high = min(low + 1, len(ordered) - 1)
    return ordered[low] + (ordered[high] - ordered[low]) * (position - low)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--phrases", type=int, default=100, help="How many dataset phrases.")
    parser.add_argument("--voice", default="en-us", help="espeak-ng voice of the clips.")
    parser.add_argument("--asr", default="whisper", help="ASR engine name.")
    parser.add_argument("--sentiment-model", default=None, help="Sentiment model name.")
    parser.add_argument(
        "--batch-sizes", default="1,4,8", help="Comma-separated batch sizes for throughput."
    )
    parser.add_argument("--json", default=None, help="Also write the figures to this file.")
    args = parser.parse_args()

    phrases = load_dataset()[: args.phrases]
    clips = [synthesize(p.text, args.voice) for p in phrases]
    seconds = [len(c) / SAMPLE_RATE for c in clips]

    start = time.perf_counter()
    feedback = VoiceFeedback(args.asr, args.sentiment_model)
    feedback(clips[0], SAMPLE_RATE)  # warm-up: first-call allocations are not steady state
    load_seconds = time.perf_counter() - start

    latencies, cpu_times, right, wrong, abstained = [], [], 0, 0, 0
    for phrase, clip in zip(phrases, clips, strict=True):
        wall, cpu = time.perf_counter(), time.process_time()
        result = feedback(clip, SAMPLE_RATE)
        latencies.append(time.perf_counter() - wall)
        cpu_times.append(time.process_time() - cpu)
        right += result.reward is not None and result.reward * phrase.label > 0
        wrong += result.reward is not None and result.reward * phrase.label < 0
        abstained += result.reward is None

    throughput = {}
    for size in (int(s) for s in args.batch_sizes.split(",")):
        wall = time.perf_counter()
        for i in range(0, len(clips), size):
            feedback.batch(clips[i : i + size], sample_rate=SAMPLE_RATE)
        throughput[size] = len(clips) / (time.perf_counter() - wall)

    figures = {
        "asr": feedback.asr.name,
        "sentiment": feedback.sentiment.name,
        "voice": args.voice,
        "utterances": len(clips),
        "clip_seconds_mean": statistics.mean(seconds),
        "load_seconds": load_seconds,
        "latency_p50_s": percentile(latencies, 50),
        "latency_p95_s": percentile(latencies, 95),
        "cpu_p50_s": percentile(cpu_times, 50),
        "sign_accuracy": right / len(clips),
        "wrong_sign_rate": wrong / len(clips),
        "abstain_rate": abstained / len(clips),
        "min_confidence": feedback.min_confidence,
        "throughput_per_s": throughput,
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "load_average": os.getloadavg()[0],
        "cpus": os.cpu_count(),
    }
    print(
        f"to_reward on {len(clips)} clips ({figures['clip_seconds_mean']:.2f} s mean), "
        f"{figures['asr']} + {figures['sentiment']}"
    )
    print(f"  load (incl. warm-up call) {load_seconds:6.2f} s")
    print(
        f"  latency p50 {figures['latency_p50_s'] * 1000:6.0f} ms   "
        f"p95 {figures['latency_p95_s'] * 1000:6.0f} ms   cpu p50 "
        f"{figures['cpu_p50_s'] * 1000:6.0f} ms"
    )
    for size, rate in throughput.items():
        print(f"  batch {size:>2}: {rate:5.2f} utterances/s")
    print(
        f"  end-to-end sign accuracy {figures['sign_accuracy']:.3f}, wrong sign "
        f"{figures['wrong_sign_rate']:.3f}, abstained {figures['abstain_rate']:.3f} "
        f"(min_confidence {feedback.min_confidence})"
    )
    print(
        f"  peak RSS {figures['peak_rss_mb']:.0f} MB   load average "
        f"{figures['load_average']:.1f} on {figures['cpus']} cores"
    )
    if args.json:
        Path(args.json).write_text(json.dumps(figures, indent=1))


if __name__ == "__main__":
    main()
