"""PocketSphinx engine: a phrase grammar accepts its phrases and rejects other speech."""

import numpy as np
import pytest

from voicereward.speech.asr import NO_SPEECH, OUT_OF_GRAMMAR, ASRError, load_engine
from voicereward.speech.asr.sphinx_engine import jsgf_grammar
from voicereward.speech.audio import SAMPLE_RATE
from voicereward.speech.tts import synthesize

GRAMMAR = ["Well done", "Good job", "Too high", "Try again", "That is not how you do it"]


@pytest.fixture(scope="module")
def grammar_engine():
    return load_engine("pocketsphinx", vocabulary=GRAMMAR)


@pytest.mark.parametrize("phrase", ["Too high", "Try again"])
def test_in_grammar_phrase_is_recognised(grammar_engine, phrase):
    transcript = grammar_engine.transcribe(synthesize(phrase), SAMPLE_RATE)
    assert transcript.text == phrase.lower()
    assert transcript.reason is None
    assert 0.0 <= transcript.confidence <= 1.0
    assert transcript.engine == "pocketsphinx:grammar"


@pytest.mark.parametrize("sentence", ["What time is it", "Turn on the light"])
def test_out_of_grammar_sentence_is_rejected(grammar_engine, sentence):
    transcript = grammar_engine.transcribe(synthesize(sentence), SAMPLE_RATE)
    assert transcript.text == ""
    assert transcript.reason == OUT_OF_GRAMMAR


def test_silence_is_no_speech(grammar_engine):
    transcript = grammar_engine.transcribe(np.zeros(SAMPLE_RATE, dtype=np.float32), SAMPLE_RATE)
    assert (transcript.text, transcript.reason) == ("", NO_SPEECH)


def test_words_missing_from_the_dictionary_are_reported():
    with pytest.raises(ASRError, match="zorblaxify"):
        load_engine("pocketsphinx", vocabulary=["Well done", "zorblaxify it"])


def test_grammar_lists_each_phrase_as_an_alternative():
    grammar = jsgf_grammar(["well done", "try again"])
    assert grammar.startswith("#JSGF V1.0;")
    assert "public <phrase> = ( well done ) | ( try again );" in grammar
