"""The voice trainer's clips: every (voice, phrase) clip through the pipeline once, cached.

The clip values are cached on disk (:func:`clip_cache_dir`) under a hash of the pipeline's
configuration (sentiment model and head file, dataset, voices, speech settings; built by
:func:`voicereward.experiments.sources.build_feedback_source`). The cache is not keyed by the
pipeline's code (it changes often while it is developed); a warning says when the code
differs from the code that filled the cache (:data:`~.fingerprint.PIPELINE_MODULES`), and
deleting the cache recomputes it.
"""

from __future__ import annotations

import hashlib
import json
import logging
import zlib
from collections.abc import Callable
from pathlib import Path
from typing import Any

from voicereward.errors import UserError
from voicereward.experiments.fingerprint import PIPELINE_MODULES, code_fingerprint
from voicereward.files import write_atomic
from voicereward.resources import cache_dir

log = logging.getLogger(__name__)


class ClipsNotCached(UserError):
    """A voice trainer's clips were asked for without computing them (``--report-only``),
    and some are not in the cache: no run of that trainer can be in the store either."""


def clip_cache_dir() -> Path:
    """Where precomputed pipeline outputs are cached: the sub-folder ``clips`` of the cache
    folder (:func:`voicereward.resources.cache_dir`)."""
    return cache_dir() / "clips"


def clip_values(
    phrases: list[tuple[str, int]],
    config: dict[str, Any],
    cache_dir: Path,
    on_clip: Callable[[int, int], None] | None,
    compute: bool,
) -> dict[str, float | None]:
    """Every (voice, phrase) clip through tts.synthesize -> reward.to_reward, once.

    The cache file is named by a hash of the pipeline's configuration; it also records a
    hash of the pipeline's code, and a warning is logged when that code has changed since
    (delete the cache to recompute).

    :param phrases: the feedback dataset as (text, label) pairs
    :param config: the voice pipeline's configuration (``sources._pipeline_config``): its
        voices, and the speech conditions ``snr_db`` and ``min_confidence`` when set
    :param cache_dir: the cache folder (:func:`clip_cache_dir`)
    :param on_clip: progress, called with (clips done, clips in all) while computing
    :param compute: ``False``: cached clips only
    :return: ``"voice\\ttext"`` -> the pipeline's feedback value (None: not understood)
    :raises ClipsNotCached: ``compute`` is False and some clips are not cached
    """

    def listen(audio: Any) -> float | None:
        from voicereward.reward.pipeline import to_reward
        from voicereward.speech.audio import SAMPLE_RATE

        # No gate means the trainer always answers, as in the committed grids (the library's
        # default now abstains below its calibrated confidence).
        value = to_reward(audio, SAMPLE_RATE, min_confidence=config.get("min_confidence"))
        return None if value is None else float(value)

    texts = [text for text, _ in phrases]
    return _spoken_outputs(
        texts, config, cache_dir / f"{_digest(config)}.json", on_clip, compute, listen
    )


def correction_values(
    texts: list[str],
    config: dict[str, Any],
    cache_dir: Path,
    on_clip: Callable[[int, int], None] | None,
    compute: bool,
) -> dict[str, list]:
    """Every (voice, correction text) clip through the pipeline with its intent reader, once:
    what a :class:`~voicereward.rl.feedback.VoiceTrainer` passes on of a spoken correction
    (:func:`voicereward.rl.feedback.heard_correction`). Cached as :func:`clip_values` is, in
    a file of its own (the configuration also names the texts and the intent head).

    :return: ``"voice\\ttext"`` -> ``[value, intent, advice]`` (all None: no feedback)
    """

    def listen(audio: Any) -> list:
        from voicereward.reward.pipeline import shared_feedback
        from voicereward.rl.feedback import heard_correction
        from voicereward.speech.audio import SAMPLE_RATE

        gate = config.get("min_confidence")
        return list(heard_correction(shared_feedback(min_confidence=gate)(audio, SAMPLE_RATE)))

    path = cache_dir / f"corrections-{_digest(config)}.json"
    return _spoken_outputs(texts, config, path, on_clip, compute, listen)


def _digest(config: dict[str, Any]) -> str:
    return hashlib.sha256(json.dumps(config, sort_keys=True).encode()).hexdigest()[:16]


def _spoken_outputs(
    texts: list[str],
    config: dict[str, Any],
    cache_path: Path,
    on_clip: Callable[[int, int], None] | None,
    compute: bool,
    listen: Callable[[Any], Any],
) -> dict[str, Any]:
    """``listen`` of every (voice of ``config``, text) clip, synthesised (noise mixed in at
    the configuration's SNR) and computed once, kept in ``cache_path``."""
    from voicereward.speech import tts

    code = code_fingerprint(PIPELINE_MODULES)
    cached: dict[str, Any] = {"values": {}, "pipeline_code": code}
    if cache_path.is_file():
        cached = json.loads(cache_path.read_text())
        if cached.get("pipeline_code") != code:
            log.warning(
                "the clip cache %s was computed by other pipeline code; delete it to recompute",
                cache_path,
            )
    values = cached["values"]
    wanted = [f"{voice}\t{text}" for voice in config["voices"] for text in texts]
    missing = [key for key in wanted if key not in values]
    if missing and not compute:
        raise ClipsNotCached(
            f"{len(missing)} voice clips are not in the cache {cache_path}; "
            "run the experiment without --report-only to compute them"
        )
    if missing:
        from voicereward.speech.audio import add_noise

        snr_db = config.get("snr_db")
        for done, key in enumerate(missing, 1):
            voice, text = key.split("\t", 1)
            audio = tts.synthesize(text, voice)
            if snr_db is not None:  # a stable per-clip noise seed (str hash() is not)
                audio = add_noise(audio, snr_db, zlib.crc32(f"{key}\t{snr_db:g}".encode()))
            values[key] = listen(audio)
            if done % 20 == 0 or done == len(missing):  # keep progress if interrupted
                payload = {"config": config, "pipeline_code": cached["pipeline_code"]}
                _write_json_atomic(cache_path, payload | {"values": values})
            if on_clip is not None:
                on_clip(done, len(missing))
    return {key: values[key] for key in wanted}


def _write_json_atomic(path: Path, payload: Any) -> None:
    write_atomic(path, json.dumps(payload, indent=1, sort_keys=True))
