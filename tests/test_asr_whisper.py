"""Whisper engine (the default): English phrases, no-speech handling, caching, threads."""

from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from voicereward.speech.asr import NO_SPEECH, ASRError, Transcript, load_engine, transcribe
from voicereward.speech.asr.text import normalize_text
from voicereward.speech.asr.whisper_engine import WhisperEngine
from voicereward.speech.audio import SAMPLE_RATE, pad_silence, save_audio
from voicereward.speech.tts import synthesize

PHRASES = ["Try again", "Much better", "You can do better"]


@pytest.fixture(scope="module")
def engine():
    return load_engine("whisper")


@pytest.mark.parametrize("phrase", PHRASES)
def test_english_phrases_are_transcribed(engine, phrase):
    transcript = engine.transcribe(synthesize(phrase, "en-us"), SAMPLE_RATE)
    assert normalize_text(transcript.text) == normalize_text(phrase)
    assert transcript.reason is None
    assert 0.0 < transcript.confidence <= 1.0
    assert transcript.engine.startswith("whisper:")
    assert transcript.seconds > 0


def test_dataset_vocabulary_fixes_phrases_whisper_alone_gets_wrong(engine):
    plain = load_engine("whisper", vocabulary=None)
    hinted = load_engine("whisper", hint="sentences")
    for phrase, voice, tuned in [("Dire", "en-us", engine), ("Wrong", "en-us", hinted)]:
        clip = synthesize(phrase, voice)
        assert normalize_text(plain.transcribe(clip, SAMPLE_RATE).text) != phrase.lower()
        assert normalize_text(tuned.transcribe(clip, SAMPLE_RATE).text) == phrase.lower()


def test_speech_outside_the_dataset_is_transcribed_freely(engine):
    transcript = engine.transcribe(synthesize("Turn on the light", "en-gb"), SAMPLE_RATE)
    assert normalize_text(transcript.text) == "turn on the light"


def _tone() -> np.ndarray:
    t = np.arange(SAMPLE_RATE) / SAMPLE_RATE
    return (0.5 * np.sin(2 * np.pi * 440 * t)).astype(np.float32)


@pytest.mark.parametrize(
    "audio",
    [
        np.zeros(2 * SAMPLE_RATE, dtype=np.float32),
        _tone(),
        (0.05 * np.random.default_rng(1).standard_normal(SAMPLE_RATE)).astype(np.float32),
    ],
    ids=["silence", "tone", "noise"],
)
def test_non_speech_gives_no_text(engine, audio):
    transcript = engine.transcribe(audio, SAMPLE_RATE)
    assert transcript == Transcript("", None, engine.name, transcript.seconds, NO_SPEECH)


def test_files_and_the_module_level_function(tmp_path):
    path = tmp_path / "clip.wav"
    save_audio(path, synthesize("Try again", "en-gb"))
    assert normalize_text(transcribe(path).text) == "try again"
    assert normalize_text(transcribe(path.read_bytes()).text) == "try again"


def test_engines_are_cached_per_name_and_options(engine):
    assert load_engine("whisper") is engine
    assert load_engine("whisper", beam_size=2) is not engine
    assert load_engine("whisper", beam_size=2) is load_engine("whisper", beam_size=2)


def test_batch_keeps_order(engine):
    clips = [synthesize(phrase, "en-gb") for phrase in PHRASES]
    texts = [normalize_text(t.text) for t in engine.transcribe_batch(clips, SAMPLE_RATE)]
    assert texts == [normalize_text(phrase) for phrase in PHRASES]


def test_threads_get_the_same_answers_as_serial_calls(engine):
    clips = [synthesize(phrase, voice) for phrase in PHRASES[:2] for voice in ("en-us", "en-gb")]
    serial = [engine.transcribe(clip, SAMPLE_RATE).text for clip in clips]
    with ThreadPoolExecutor(max_workers=3) as pool:
        threaded = list(pool.map(lambda clip: engine.transcribe(clip, SAMPLE_RATE).text, clips))
    assert threaded == serial


def test_clips_longer_than_the_window_use_the_full_decoder():
    engine = load_engine("whisper", model="tiny.en", window_seconds=5, vocabulary=None)
    clip = pad_silence(synthesize("Try again"), 1.0, 5.0)  # about 6.6 s > the 5 s window
    assert normalize_text(engine.transcribe(clip, SAMPLE_RATE).text) == "try again"


def test_bad_options_are_user_errors():
    with pytest.raises(ASRError, match="unknown ASR engine"):
        load_engine("siri")
    with pytest.raises(ASRError, match="window_seconds"):
        load_engine("whisper", window_seconds=45)
    with pytest.raises(ASRError, match="not found"):
        load_engine("whisper", model="./no/such/model")


def test_vocabulary_preference_picks_a_close_phrase_only():
    chooser = WhisperEngine.__new__(WhisperEngine)
    chooser.prefer_vocabulary = 1.0
    chooser._vocabulary = {"fine", "well done"}
    assert chooser._choose([("I'm", -0.9), ("Fine.", -1.5)]) == ("Fine.", -1.5)
    assert chooser._choose([("I'm", -0.2), ("Fine.", -1.5)]) == ("I'm", -0.2)  # too far
    assert chooser._choose([("Well done!", -0.5), ("Fine.", -0.1)]) == ("Well done!", -0.5)
    chooser.prefer_vocabulary = None
    assert chooser._choose([("I'm", -0.9), ("Fine.", -1.0)]) == ("I'm", -0.9)


def test_closed_vocabulary_snaps_a_mishearing_and_leaves_far_speech(engine):
    snapping = load_engine("whisper", snap_vocabulary=0.3)
    # tiny.en hears espeak's "Strict" as "Tricked" (0.17 apart in phonemes).
    strict = synthesize("Strict", "en-us")
    assert normalize_text(engine.transcribe(strict, SAMPLE_RATE).text) != "strict"
    assert snapping.transcribe(strict, SAMPLE_RATE).text == "Strict"
    far = snapping.transcribe(synthesize("Turn on the light", "en-gb"), SAMPLE_RATE)
    assert normalize_text(far.text) == "turn on the light"
    with pytest.raises(ASRError, match="snap_vocabulary"):
        load_engine("whisper", snap_vocabulary=1.5)
    with pytest.raises(ASRError, match="needs a vocabulary"):
        load_engine("whisper", vocabulary=None, snap_vocabulary=0.3)


LONG_SENTENCE = (
    "That was much better than before, but next time please lift your end of the table a "
    "little more slowly and keep it level until the cup stops moving."
)


def test_a_long_sentence_is_transcribed_to_the_end(engine):
    # 29 words, 7.8 s of espeak speech: inside the 10 s window, past a fixed 32-token cap
    # (which stopped after "lift your end on the table").
    assert len(LONG_SENTENCE.split()) >= 25
    heard = normalize_text(engine.transcribe(synthesize(LONG_SENTENCE), SAMPLE_RATE).text)
    assert heard.endswith("until the cup stops moving"), heard
    assert abs(len(heard.split()) - len(LONG_SENTENCE.split())) <= 2


def test_the_token_cap_grows_with_the_clip_and_stays_bounded(engine):
    assert engine.token_cap(1.0) == engine.min_new_tokens == 32
    assert engine.token_cap(8.0) == 64  # 8 tokens a second
    assert engine.token_cap(600.0) == engine.max_new_tokens
    with pytest.raises(ASRError, match="min_new_tokens"):
        load_engine("whisper", min_new_tokens=300)
