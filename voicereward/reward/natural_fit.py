"""The natural-speech corpus in the gate's fit: clips, cached transcripts, per-clip records.

``corpora/natural/`` (issue 28) holds what a trainer might actually say, split by text into
``fit`` / ``validation`` / ``evaluation``; each split has its own voices
(:data:`SPLIT_VOICES`), spoken clean and at 10 dB. The calibrated gate is fitted on the
``fit`` clips (with the dataset's calibration clips, :mod:`voicereward.reward.calibration_fit`)
and its threshold chosen on the ``validation`` clips; the ``evaluation`` split is frozen and
this module refuses to read it.

Recognition is the slow part (about 0.4 s a clip on one core) and does not depend on the
sentiment model, so transcripts are cached on disk per clip and engine settings
(:class:`CachedTranscriber`), and :func:`prefetch` fills that cache with worker processes:
a refit after a new sentiment model only re-scores text.
"""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import json
import os
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from voicereward.corpora import NATURAL_VOICES, length_bucket, load_natural
from voicereward.errors import UserError
from voicereward.speech import tts

SPLIT_VOICES: dict[str, tuple[str, ...]] = {
    split: NATURAL_VOICES[split] for split in ("fit", "validation")
}
"""The voices of the splits this module reads (``corpora/natural/README.md``); the
evaluation split and its voices are read by no fit."""
SNRS_DB: tuple[float | None, ...] = (None, 10.0)
FIT_ROTATED: tuple[str, ...] = SPLIT_VOICES["fit"]
"""The gate's fit speaks each fit text in one of its four voices (text ``i`` in voice
``i mod 4``, clean and at 10 dB): every voice represented at a quarter of the clips, since
recognition on two shared cores (about 1 clip a second) could not afford all of them."""


@dataclasses.dataclass(frozen=True)
class NaturalClip:
    """One synthesized clip of the natural corpus."""

    path: Path
    text: str
    sign: int
    kind: str
    words: int
    voice: str
    condition: str

    @property
    def label(self) -> int:
        """The sign under the name :class:`voicereward.reward.evaluation.Clip` gives it."""
        return self.sign

    def record_fields(self) -> dict[str, Any]:
        """What a gate record (:func:`voicereward.reward.calibration_fit.run_clips`) adds for a
        natural clip: the kind and length its figures are broken down by."""
        return {
            "kind": self.kind,
            "words": self.words,
            "bucket": length_bucket(self.words),
            "verdict": self.sign != 0,
        }


def load_split(split: str) -> list[dict[str, Any]]:
    """The rows (``text``, ``sign``, ``kind``, ``words``) of ``fit`` or ``validation``.

    :raises UserError: for any other split (the evaluation split is frozen).
    """
    if split not in SPLIT_VOICES:
        raise UserError(
            f"natural split {split!r} is not for fitting or choosing; use one of "
            f"{', '.join(SPLIT_VOICES)} (the evaluation split is frozen: only "
            "`voicereward eval --natural evaluation` reads it)"
        )
    return [
        {"text": u.text, "sign": u.sign, "kind": u.kind, "words": u.words}
        for u in load_natural(split)
    ]


def synthesize_split(
    split: str,
    folder: str | os.PathLike,
    voices: Sequence[str] | None = None,
    rotate: Sequence[str] = (),
) -> list[NaturalClip]:
    """Speak ``split`` in its voices x :data:`SNRS_DB` into ``folder`` (one sub-folder per
    voice; noise seeded per clip as :func:`voicereward.speech.tts.write_synthesized_set`
    does), reusing clips already there, and return them voice by voice.

    :param rotate: voices that share the texts: text ``i`` is spoken by the ``i mod n``-th of
        them only (the other voices speak every text).
    """
    rows = load_split(split)
    by_text = {r["text"]: r for r in rows}
    clips = []
    for v, voice in enumerate(voices or SPLIT_VOICES[split]):
        chosen = rows
        if voice in rotate:
            k = list(rotate).index(voice)
            chosen = [r for i, r in enumerate(rows) if i % len(rotate) == k]
        phrases = [tts.SpokenPhrase(r["text"], r["sign"]) for r in chosen]
        where = Path(folder) / split / (f"voice{v}" if voice not in rotate else f"rotated{v}")
        manifest = where / "manifest.csv"
        if not _manifest_matches(manifest, phrases, voice):
            tts.write_synthesized_set(phrases, where, voices=[voice], snrs_db=SNRS_DB)
        with open(manifest, newline="", encoding="utf-8") as handle:
            listed = list(csv.DictReader(handle))
        for entry in listed:
            row = by_text[entry["text"]]
            clips.append(
                NaturalClip(
                    where / entry["path"],
                    row["text"],
                    row["sign"],
                    row["kind"],
                    row["words"],
                    entry["voice"],
                    entry["condition"],
                )
            )
    return clips


def gate_clips(split: str, folder: str | os.PathLike) -> list[NaturalClip]:
    """The clips of ``split`` the gate uses: every validation clip; each fit text in one of
    the fit voices (:data:`FIT_ROTATED`)."""
    return synthesize_split(split, folder, rotate=FIT_ROTATED if split == "fit" else ())


def _manifest_matches(manifest: Path, phrases: Sequence[tts.SpokenPhrase], voice: str) -> bool:
    """Whether ``manifest`` lists exactly these phrases in ``voice``, every file present."""
    if not manifest.is_file():
        return False
    with open(manifest, newline="", encoding="utf-8") as handle:
        listed = list(csv.DictReader(handle))
    wanted = {(p.text, voice, tts.condition_name(s)) for p in phrases for s in SNRS_DB}
    have = {(r["text"], r["voice"], r["condition"]) for r in listed}
    return have == wanted and all((manifest.parent / r["path"]).is_file() for r in listed)


class CachedTranscriber:
    """An ASR engine whose transcripts are kept on disk per clip (by its samples' hash).

    :param engine: the engine (its ``name`` and options fix the cache file).
    :param path: the JSON cache file; ``None`` keeps nothing.
    """

    def __init__(self, engine: Any, path: str | os.PathLike | None) -> None:
        self.engine = engine
        self.name = engine.name
        self.path = Path(path) if path else None
        self._lock = threading.Lock()
        self._known: dict[str, dict] = {}
        if self.path is not None and self.path.is_file():
            self._known = json.loads(self.path.read_text(encoding="utf-8"))

    def transcribe(self, audio: np.ndarray, sample_rate: int | None = None) -> Any:
        from voicereward.speech.asr import Transcript

        key = clip_key(audio)
        with self._lock:
            known = self._known.get(key)
        if known is not None:
            return Transcript(**{**known, "alternatives": tuple(known["alternatives"])})
        transcript = self.engine.transcribe(audio, sample_rate)
        self.remember(key, dataclasses.asdict(transcript))
        return transcript

    def transcribe_batch(self, audios: Sequence[np.ndarray], sample_rate: int | None = None):
        return [self.transcribe(audio, sample_rate) for audio in audios]

    def knows(self, key: str) -> bool:
        """Whether the clip with this :func:`clip_key` has a cached transcript."""
        with self._lock:
            return key in self._known

    def known(self, key: str) -> dict | None:
        """The cached transcript (as a dict) of the clip with this key, if any."""
        with self._lock:
            return self._known.get(key)

    def remember(self, key: str, transcript: Mapping[str, Any]) -> None:
        """Cache a transcript (a :class:`Transcript` as a dict) under ``key``."""
        with self._lock:
            self._known[key] = dict(transcript)

    def save(self) -> None:
        if self.path is not None:
            from voicereward.files import write_atomic

            with self._lock:
                text = json.dumps(self._known)
            write_atomic(self.path, text)


def clip_key(samples: np.ndarray) -> str:
    """The cache key of a clip: the hash of its 16 kHz float32 samples."""
    return hashlib.sha1(np.ascontiguousarray(samples, dtype=np.float32).tobytes()).hexdigest()


def engine_fingerprint(engine: Any) -> str:
    """The engine's name and the options that change what it hears."""
    options = {
        key: repr(value)
        for key, value in sorted(vars(engine).items())
        if isinstance(value, (int, float, str, tuple, type(None))) or key == "hint_tokens"
    }
    return hashlib.sha1(f"{engine.name}|{options}".encode()).hexdigest()[:12]


def transcript_cache(engine: Any) -> Path:
    """The cache file of this engine's transcripts (shared by every fit and script)."""
    from voicereward.resources import cache_dir

    return cache_dir() / "calibration" / f"asr-{engine_fingerprint(engine)}.json"


_worker_engine: Any = None


def _start_worker(options: dict[str, Any]) -> None:
    global _worker_engine
    from voicereward.speech.asr import load_engine

    _worker_engine = load_engine("whisper", cpu_threads=1, **options)


def _transcribe_files(paths: list[str]) -> list[tuple[str, dict]]:
    from voicereward.speech.audio import SAMPLE_RATE, load_audio

    out = []
    for path in paths:
        samples = load_audio(path)
        transcript = _worker_engine.transcribe(samples, SAMPLE_RATE)
        out.append((clip_key(samples), dataclasses.asdict(transcript)))
    return out


def prefetch(
    paths: Sequence[str | os.PathLike],
    transcriber: CachedTranscriber,
    options: Mapping[str, Any],
    workers: int = 2,
    progress: Callable[[str], None] | None = None,
) -> int:
    """Transcribe the clips ``transcriber`` has not cached yet, in ``workers`` processes (one
    core each) of the Whisper engine built with ``options``, and save the cache now and then.

    :return: how many clips were transcribed.
    """
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from multiprocessing import get_context

    from voicereward.speech.audio import load_audio

    todo = [str(p) for p in paths if not transcriber.knows(clip_key(load_audio(p)))]
    if not todo:
        return 0
    say = progress or (lambda _line: None)
    started, done = time.perf_counter(), 0
    chunks = [todo[i : i + 16] for i in range(0, len(todo), 16)]
    with ProcessPoolExecutor(
        max_workers=workers,
        mp_context=get_context("spawn"),
        initializer=_start_worker,
        initargs=(dict(options),),
    ) as pool:
        for future in as_completed([pool.submit(_transcribe_files, c) for c in chunks]):
            for key, transcript in future.result():
                transcriber.remember(key, transcript)
            done += 16
            if done % 192 == 0:
                transcriber.save()  # a killed run keeps what it heard
                seconds = time.perf_counter() - started
                say(f"  {min(done, len(todo))}/{len(todo)} clips, {seconds:.0f} s")
    transcriber.save()
    return len(todo)


# -- the gate's threshold and figures ---------------------------------------------------------

VALIDATION_MAX_WRONG: dict[str, float] = {"clean": 0.03, "snr10": 0.05}
"""The corpus rule's wrong-sign limits on the validation verdict clips, per condition."""
DATASET_MAX_WRONG = 0.04
"""The rule's limit on the wrong sign behind the gate on the dataset (``voicereward eval``)."""
THRESHOLDS = tuple(round(0.01 * i, 2) for i in range(101))

Confidence = Callable[[Mapping[str, Any]], "float | None"]


def figures(
    records: Sequence[Mapping[str, Any]], confidence: Confidence, threshold: float | None
) -> dict[str, float]:
    """Coverage and wrong- / right-sign rates over ``records`` at a threshold (``None``:
    always answer); a clip answers when it has a score and its confidence reaches the
    threshold."""
    n = len(records)
    answered = [
        r
        for r in records
        if r["score"] is not None
        and (threshold is None or (p := confidence(r)) is None or p >= threshold)
    ]
    share = (lambda k: k / n) if n else (lambda _k: float("nan"))
    return {
        "n": n,
        "coverage": share(len(answered)),
        "wrong_sign_rate": share(sum(bool(r["wrong"]) for r in answered)),
        "correct_sign_rate": share(sum(bool(r["right"]) for r in answered)),
    }


def meets_rule(
    validation: Sequence[Mapping[str, Any]],
    dataset: Sequence[Mapping[str, Any]],
    confidence: Confidence,
    threshold: float,
) -> bool:
    """Whether the gate at ``threshold`` meets the corpus rule's constraint: wrong sign
    within :data:`VALIDATION_MAX_WRONG` on each condition's validation verdict clips and
    within :data:`DATASET_MAX_WRONG` on the dataset clips."""
    verdicts = [r for r in validation if r["label"] != 0]
    for condition, limit in VALIDATION_MAX_WRONG.items():
        chosen = [r for r in verdicts if r["condition"] == condition]
        if chosen and figures(chosen, confidence, threshold)["wrong_sign_rate"] > limit:
            return False
    return not dataset or figures(dataset, confidence, threshold)["wrong_sign_rate"] <= (
        DATASET_MAX_WRONG
    )


def choose_threshold(
    validation: Sequence[Mapping[str, Any]],
    dataset: Sequence[Mapping[str, Any]],
    confidence: Confidence,
) -> float | None:
    """The lowest threshold (0.00-1.00, steps of 0.01) meeting :func:`meets_rule`, i.e. the
    most coverage the rule allows; ``None`` when none meets it."""
    for t in THRESHOLDS:
        if meets_rule(validation, dataset, confidence, t):
            return t
    return None


def grouped(records: Sequence[Mapping[str, Any]], key: Callable) -> dict[str, list]:
    """``records`` grouped by ``key(record)``, groups sorted by name."""
    groups: dict[str, list] = {}
    for r in records:
        groups.setdefault(str(key(r)), []).append(r)
    return dict(sorted(groups.items()))


def summary(
    validation: Sequence[Mapping[str, Any]],
    dataset: Sequence[Mapping[str, Any]],
    confidence: Confidence,
    threshold: float | None,
) -> dict[str, Any]:
    """The gate's figures at ``threshold``: on the validation verdict clips per condition,
    per condition and length bucket, per condition and kind (gated and always answering),
    the no-verdict clips' share given feedback, reliability bins and ECE of the heard verdict
    clips; on the dataset clips overall and per condition."""
    from voicereward.reward.calibration import expected_calibration_error, reliability_bins

    verdicts = [r for r in validation if r["label"] != 0]

    def both(rs):
        return {
            "gated": figures(rs, confidence, threshold),
            "always": figures(rs, confidence, None),
        }

    heard = [r for r in verdicts if r["heard"]]
    ps = [confidence(r) for r in heard]
    no_verdict = [r for r in validation if r["label"] == 0]
    return {
        "threshold": threshold,
        "validation": {
            "by_condition": {c: both(rs) for c, rs in grouped(verdicts, _condition).items()},
            "by_condition_bucket": {
                c: {b: both(g) for b, g in grouped(rs, lambda r: r["bucket"]).items()}
                for c, rs in grouped(verdicts, _condition).items()
            },
            "by_condition_kind": {
                c: {k: both(g) for k, g in grouped(rs, lambda r: r["kind"]).items()}
                for c, rs in grouped(verdicts, _condition).items()
            },
            "by_voice_condition": {
                v: both(rs)
                for v, rs in grouped(verdicts, lambda r: f"{r['voice']}/{r['condition']}").items()
            },
            "no_verdict_given_feedback": {
                c: figures(rs, confidence, threshold)["coverage"]
                for c, rs in grouped(no_verdict, _condition).items()
            },
            "ece": expected_calibration_error(ps, [r["right"] for r in heard]) if heard else None,
            "reliability": reliability_bins(ps, [r["right"] for r in heard]) if heard else [],
        },
        "dataset": {
            "all": both(dataset),
            "by_condition": {c: both(rs) for c, rs in grouped(dataset, _condition).items()},
        }
        if dataset
        else None,
    }


def _condition(record: Mapping[str, Any]) -> str:
    return record["condition"]


def add_phrase_distances(records: Sequence[dict[str, Any]]) -> None:
    """Add ``phrase_distance`` to the signals of heard records (for calibrators that use it;
    one espeak-ng phonemiser pass over the transcripts)."""
    from voicereward.corpora import load_dataset
    from voicereward.speech.asr.snap import PhraseSnapper

    heard = [r for r in records if r["heard"] and "phrase_distance" not in r["signals"]]
    if not heard:
        return
    snapper = PhraseSnapper([p.text for p in load_dataset()], 1.0)
    snapper.sounds([r["transcript"] for r in heard])
    for r in heard:
        r["signals"]["phrase_distance"] = snapper.nearest(r["transcript"])[1]


def file_sha256(path: str | os.PathLike) -> str | None:
    """The sha256 of a file (``None`` when it is missing): which sentiment model a fit saw."""
    from voicereward.files import file_sha256 as sha256

    return sha256(path) if Path(path).is_file() else None


# -- the clip sets of the gate's fit ------------------------------------------------------------

DATASET_VOICES: tuple[str, ...] = ("en-us", "en-gb", "en-us+f3", tts.HIBARI_VOICE)
"""``voicereward eval``'s default voices but ``piper:joe`` (an evaluation voice of the natural
corpus): the dataset check of the gate's rule."""


def clip_folder() -> Path:
    """Where the gate's synthesized clips are kept between fits (they are deterministic)."""
    from voicereward.resources import cache_dir

    return cache_dir() / "calibration" / "clips"


def dataset_eval_clips(folder: str | os.PathLike) -> list[Any]:
    """The 100 dataset phrases in :data:`DATASET_VOICES` x :data:`SNRS_DB`, spoken as
    ``voicereward eval`` speaks them (the same samples), kept in ``folder``."""
    from voicereward.reward import evaluation

    folder = Path(folder)
    manifest = folder / "manifest.csv"
    if manifest.is_file():
        clips = evaluation.read_manifest(manifest)
        if {c.voice for c in clips} == set(DATASET_VOICES) and len(clips) == 100 * len(
            DATASET_VOICES
        ) * len(SNRS_DB):
            return clips
    return evaluation.synthesize_dataset(folder, DATASET_VOICES, SNRS_DB)


def exact_rate(records: Sequence[Mapping[str, Any]]) -> float | None:
    """The share of ``records`` whose transcript equals the text (after normalising)."""
    from voicereward.corpora import normalize

    if not records:
        return None
    return sum(normalize(r["transcript"]) == normalize(r["text"]) for r in records) / len(records)


def sentiment_files() -> dict[str, Any]:
    """The default sentiment model's files as a fit saw them (sha256 and the metadata's
    accuracy), since the gate depends on its scores."""
    from voicereward import resources

    meta_path = resources.DATA_DIR / "sentiment_student.json"
    try:
        meta = json.loads(meta_path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        meta = {}
    return {
        "json_sha256": file_sha256(meta_path),
        "weights_sha256": file_sha256(resources.DATA_DIR / "sentiment_student.safetensors"),
        "accuracy": meta.get("accuracy"),
    }
