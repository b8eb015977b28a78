"""What trailing bytes cost (issue 33, item 3): a 1 s WAV followed by 1.5 GB of trailing
bytes (a sparse file, so building it costs no disk), read by ``load_audio`` and by the
``voicereward reward`` path, against the same WAV without them.

Each measurement runs in a fresh process, so that one's memory does not hide another's:

- ``load_audio``: the process's peak RSS (ru_maxrss) after importing the module and after
  the call, the call's wall time and the bytes the process read (``rchar`` of
  /proc/self/io);
- ``reward`` in process: one VoiceFeedback (models loaded once), then the clean clip, then the
  trailing one: each call's wall time, the peak RSS before and after it;
- ``voicereward reward FILE`` as a command: its wall time and peak RSS, each clip.

Usage: ``python eval/bounded_read_bench.py [--trailing BYTES] [--skip-cli]``. The target is
< +50 MB RSS and < 1 s for the trailing clip over the clean one.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CHILD = r"""
import json, os, resource, sys, time

def rss_mb():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024

def rchar():
    try:
        with open("/proc/self/io") as f:
            return next(int(l.split()[1]) for l in f if l.startswith("rchar"))
    except OSError:
        return -1

mode, paths = sys.argv[1], sys.argv[2:]
out = {}
if mode == "load_audio":
    from voicereward.speech.audio import load_audio
    load_audio(paths[0])  # warm up: first-call imports and caches
    for path in paths:
        before, read, start = rss_mb(), rchar(), time.perf_counter()
        samples = load_audio(path)
        out[path] = {"seconds": time.perf_counter() - start, "peak_rss_mb_before": before,
                     "peak_rss_mb_after": rss_mb(), "bytes_read": rchar() - read,
                     "samples": int(samples.size)}
else:
    from voicereward.reward.pipeline import VoiceFeedback
    feedback = VoiceFeedback()
    feedback(paths[0])  # warm up the models
    for path in paths:
        before, read, start = rss_mb(), rchar(), time.perf_counter()
        result = feedback(path)
        out[path] = {"seconds": time.perf_counter() - start, "peak_rss_mb_before": before,
                     "peak_rss_mb_after": rss_mb(), "bytes_read": rchar() - read,
                     "reason": result.reason}
print(json.dumps(out))
"""


def build_clips(folder: Path, trailing: int) -> tuple[Path, Path]:
    import numpy as np
    import soundfile as sf

    samples = 0.3 * np.sin(2 * np.pi * 440 * np.arange(16000) / 16000)
    clean, padded = folder / "clean.wav", folder / "trailing.wav"
    for path in (clean, padded):
        sf.write(str(path), samples, 16000, subtype="PCM_16")
    os.truncate(padded, padded.stat().st_size + trailing)  # a hole: no disk, reads as zeros
    return clean, padded


def child(mode: str, paths: list[Path]) -> dict:
    done = subprocess.run(
        [sys.executable, "-c", CHILD, mode, *map(str, paths)],
        capture_output=True,
        text=True,
        check=True,
    )
    return json.loads(done.stdout.strip().splitlines()[-1])


def command(path: Path) -> dict:
    """``voicereward reward PATH`` in a child: wall time and the child's peak RSS."""
    start = time.perf_counter()
    process = subprocess.Popen(
        [sys.executable, "-m", "voicereward.cli.main", "reward", str(path)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    _, status, usage = os.wait4(process.pid, 0)
    seconds = time.perf_counter() - start
    output = process.stdout.read().decode().strip()
    process.stdout.close()
    process.stderr.close()
    return {
        "seconds": seconds,
        "peak_rss_mb": usage.ru_maxrss / 1024,
        "exit": os.waitstatus_to_exitcode(status),
        "output": output,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trailing", type=int, default=1_500_000_000)
    parser.add_argument("--skip-cli", action="store_true", help="Skip the command runs.")
    args = parser.parse_args()
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    with tempfile.TemporaryDirectory() as folder:
        clean, padded = build_clips(Path(folder), args.trailing)
        print(f"clips: {clean.stat().st_size:,} bytes; with trailing {padded.stat().st_size:,}")
        for mode in ("load_audio", "reward"):
            figures = child(mode, [clean, padded])
            for path, row in figures.items():
                grew = row["peak_rss_mb_after"] - row["peak_rss_mb_before"]
                print(
                    f"{mode:>10} {Path(path).name:>13}: {row['seconds'] * 1000:8.1f} ms, "
                    f"peak RSS {row['peak_rss_mb_after']:7.1f} MB (+{grew:.1f} MB in the call), "
                    f"read {row['bytes_read']:,} bytes"
                )
        if not args.skip_cli:
            rows = {path.name: command(path) for path in (clean, padded)}
            for name, row in rows.items():
                print(
                    f"voicereward reward {name:>13}: {row['seconds']:5.2f} s, peak RSS "
                    f"{row['peak_rss_mb']:7.1f} MB, exit {row['exit']}: {row['output']}"
                )
            clean_row, padded_row = rows[clean.name], rows[padded.name]
            print(
                f"trailing - clean: {padded_row['seconds'] - clean_row['seconds']:+.2f} s, "
                f"{padded_row['peak_rss_mb'] - clean_row['peak_rss_mb']:+.1f} MB peak RSS "
                "(target < 1 s, < 50 MB)"
            )


if __name__ == "__main__":
    main()
