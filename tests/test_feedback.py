"""Feedback schedules and simulated trainers (with fake language functions)."""

import numpy as np
import pytest
from rl_helpers import PHRASES, SCORES

from voicereward.errors import UserError
from voicereward.reward.pipeline import Feedback
from voicereward.rl.feedback import (
    FeedbackSchedule,
    OracleTrainer,
    SignFlipTrainer,
    TextTrainer,
    VoiceTrainer,
    make_trainer,
)


def test_no_schedule_gives_no_feedback():
    assert FeedbackSchedule("none").episodes(20_000).size == 0


def test_consec_gives_100_consecutive_feedbacks_from_the_start():
    episodes = FeedbackSchedule("consec").episodes(20_000)
    np.testing.assert_array_equal(episodes, np.arange(100))


def test_prdc_gives_10_feedbacks_every_2000_episodes_100_in_all():
    episodes = FeedbackSchedule("prdc").episodes(20_000)
    assert len(episodes) == 100
    expected = [start + k for start in range(0, 20_000, 2000) for k in range(10)]
    np.testing.assert_array_equal(episodes, expected)


def test_schedule_count_and_period_are_parameters():
    prdc = FeedbackSchedule("prdc", total=6, period=50, per_period=4)
    np.testing.assert_array_equal(prdc.episodes(1000), [0, 1, 2, 3, 50, 51])
    consec = FeedbackSchedule("consec", total=7)
    assert consec.mask(5).sum() == 5  # a short run holds fewer than total
    assert consec.mask(30).sum() == 7
    np.testing.assert_array_equal(
        FeedbackSchedule("prdc", total=100, period=2000).episodes(3000),
        list(range(10)) + list(range(2000, 2010)),
    )


def test_bad_schedules_are_user_errors():
    with pytest.raises(UserError):
        FeedbackSchedule("sometimes")
    with pytest.raises(UserError):
        FeedbackSchedule("prdc", period=5, per_period=6)


@pytest.mark.parametrize(
    "schedule",
    [
        FeedbackSchedule("none"),
        FeedbackSchedule("consec", total=7),
        FeedbackSchedule("prdc", total=100, period=2000, per_period=10),
        FeedbackSchedule("prdc", total=13, period=5, per_period=3),
        FeedbackSchedule("prdc", total=4, period=1, per_period=1),
    ],
)
def test_selects_answers_one_index_as_episodes_does(schedule):
    n = 25_000
    assert [i for i in range(n) if schedule.selects(i)] == list(schedule.episodes(n))


def test_oracle_is_exact():
    oracle = OracleTrainer()
    assert oracle(True) == 1.0 and oracle(False) == -1.0
    assert "oracle" in oracle.label


def test_text_trainer_scores_a_phrase_of_the_right_polarity_and_memoises():
    calls = []

    def score(text):
        calls.append(text)
        return SCORES[text]

    trainer = TextTrainer(score, PHRASES, seed=0)
    positives = {trainer(True) for _ in range(50)}
    negatives = {trainer(False) for _ in range(20)}
    assert positives == {0.8, 0.6}
    assert negatives == {-0.5}
    assert len(calls) == 3  # each phrase scored once
    assert "text" in trainer.label and "no ASR" in trainer.label


def test_text_trainer_is_reproducible_by_seed():
    def draw(seed):
        trainer = TextTrainer(SCORES.__getitem__, PHRASES, seed=seed)
        return [trainer(True) for _ in range(20)]

    assert draw(1) == draw(1)
    assert draw(1) != draw(2)


def test_voice_trainer_runs_each_clip_through_the_pipeline_once():
    spoken = []

    def speak(text, voice):
        spoken.append((voice, text))
        return np.full(160, SCORES[text] * (0.5 if voice == "soft" else 1.0), dtype=np.float32)

    def to_reward(audio):
        # A fake pipeline that fails to understand the soft voice's negative phrase.
        value = float(audio[0])
        return None if value == -0.25 else value

    trainer = VoiceTrainer(speak, to_reward, PHRASES, ["loud", "soft"], seed=0)
    values = [trainer(False) for _ in range(40)]
    assert set(values) == {-0.5, None}  # misrecognition reaches the agent as "no feedback"
    assert sorted(spoken) == [("loud", "try again"), ("soft", "try again")]
    trainer.precompute()
    assert len(spoken) == 6 and len(set(spoken)) == 6
    assert "ASR" in trainer.label


def test_voice_trainers_can_share_a_clip_cache():
    calls = []

    def speak(text, voice):
        calls.append(text)
        return np.zeros(1)

    cache = {}
    for seed in range(3):
        trainer = VoiceTrainer(speak, lambda audio: 1.0, PHRASES, ["v"], seed=seed, cache=cache)
        trainer.precompute()
    assert len(calls) == 3


def test_trainers_need_both_polarities_and_known_kinds():
    with pytest.raises(UserError):
        TextTrainer(SCORES.__getitem__, PHRASES[:2])
    with pytest.raises(UserError):
        make_trainer("telepathy")
    assert isinstance(make_trainer("oracle"), OracleTrainer)


def test_sign_flip_trainer_flips_about_its_share_and_keeps_no_feedback_as_none():
    flipped = SignFlipTrainer(OracleTrainer(), 0.3, seed=4)
    values = [flipped(True) for _ in range(2000)]
    assert set(values) == {1.0, -1.0}
    assert 0.26 < values.count(-1.0) / len(values) < 0.34
    again = SignFlipTrainer(OracleTrainer(), 0.3, seed=4)
    assert [again(True) for _ in range(2000)] == values  # the flips are fixed by the seed
    assert all(SignFlipTrainer(OracleTrainer(), 0.0)(False) == -1.0 for _ in range(50))

    class NeverUnderstood:
        label = "never understood"

        def __call__(self, target_reached):
            return None

    assert SignFlipTrainer(NeverUnderstood(), 1.0)(True) is None
    with pytest.raises(UserError, match=r"\[0, 1\]"):
        SignFlipTrainer(OracleTrainer(), 1.5)


def test_a_trainers_record_is_the_same_draw_as_its_value():
    def speak(text, voice):
        return np.full(160, SCORES[text], dtype=np.float32)

    def value_of(audio):
        return float(audio[0])

    for make in (
        lambda: OracleTrainer(0.5),
        lambda: TextTrainer(SCORES.__getitem__, PHRASES, seed=4, sentiment_model="fake"),
        lambda: VoiceTrainer(speak, value_of, PHRASES, ["a", "b"], seed=4),
    ):
        calls, records = make(), make()
        goods = [True, False, True, True, False] * 4
        values = [calls(good) for good in goods]
        feedbacks = [records.feedback(good) for good in goods]
        assert [f.reward for f in feedbacks] == values
        assert all(isinstance(f, Feedback) and f.reason is None for f in feedbacks)


def test_text_records_carry_the_phrase_and_voice_records_the_pipelines_own():
    trainer = TextTrainer(SCORES.__getitem__, PHRASES, seed=0, sentiment_model="fake")
    record = trainer.feedback(False)
    assert (record.transcript, record.score, record.sentiment_model) == ("try again", -0.5, "fake")

    def listen(audio):
        heard = "try again" if audio[0] < 0 else ""
        reason = None if heard else "nothing recognised"
        value = -0.5 if heard else None
        return Feedback(heard, value, value, 0.9, reason, "asr", "sent", 0.1, 0.0, 0.1)

    def speak(text, voice):
        return np.full(160, SCORES[text] if voice == "clear" else 0.0, dtype=np.float32)

    voice = VoiceTrainer(speak, listen, PHRASES, ["clear", "mumble"], seed=0)
    records = {voice.feedback(False) for _ in range(30)}
    assert {(r.transcript, r.reward, r.reason) for r in records} == {
        ("try again", -0.5, None),
        ("", None, "nothing recognised"),
    }
    assert voice.cache == {("clear", "try again"): -0.5, ("mumble", "try again"): None}
    # a value that came from a shared cache has no transcript, only the value
    cached = VoiceTrainer(speak, listen, PHRASES, ["v"], cache={("v", "try again"): -0.4})
    assert cached.feedback(False).reward == -0.4 and cached.feedback(False).transcript == ""


def fake_voice_trainer(seed):
    return VoiceTrainer(lambda text, voice: np.zeros(1), lambda audio: 1.0, PHRASES, "abc", seed)


def test_unreseeded_trainers_draw_what_they_always_drew():
    # the committed runs of the paper's grid depend on these streams: pinned draws of seed 5
    text = TextTrainer(SCORES.__getitem__, PHRASES, seed=5)
    assert [text.feedback(True).transcript for _ in range(8)] == [
        "fine", "fine", "well done", "fine", "well done", "fine", "fine", "well done"
    ]  # fmt: skip
    voice = fake_voice_trainer(5)
    assert [voice._draw(i % 2 == 0) for i in range(6)] == [
        ("c", "fine"), ("a", "try again"), ("b", "fine"),
        ("b", "try again"), ("a", "fine"), ("c", "try again"),
    ]  # fmt: skip
    flips = SignFlipTrainer(OracleTrainer(), 0.5, seed=5)
    assert [flips(True) for _ in range(8)] == [-1, -1, 1, 1, -1, -1, -1, -1]


@pytest.mark.parametrize(
    "make",
    [
        lambda seed: TextTrainer(SCORES.__getitem__, PHRASES, seed=seed),
        fake_voice_trainer,
        lambda seed: SignFlipTrainer(OracleTrainer(), 0.4, seed),
        lambda seed: SignFlipTrainer(TextTrainer(SCORES.__getitem__, PHRASES, seed), 0.4, seed),
        lambda seed: OracleTrainer(),
    ],
)
def test_reseeding_draws_as_a_trainer_made_with_that_seed(make):
    goods = [True, False, True, True, False, True] * 5

    def records(trainer):
        return [(f.transcript, f.reward) for f in map(trainer.feedback, goods)]

    used = make(0)
    records(used)
    used.reseed(7)
    assert records(used) == records(make(7))
    used.reseed(7)  # again: the same draws, from wherever it was
    fresh = make(7)
    assert [used(good) for good in goods] == [fresh(good) for good in goods]


def test_a_sign_flip_record_is_the_draw_of_its_value():
    for inner in (
        OracleTrainer,
        lambda: TextTrainer(SCORES.__getitem__, PHRASES, 1),
        lambda: fake_voice_trainer(1),
    ):
        calls, records = SignFlipTrainer(inner(), 0.5, 3), SignFlipTrainer(inner(), 0.5, 9)
        calls.reseed(3)
        records.reseed(3)
        goods = [True, False, True] * 10
        values = [calls(good) for good in goods]
        feedbacks = [records.feedback(good) for good in goods]
        assert [f.reward for f in feedbacks] == values
        flipped = [f for f in feedbacks if f.score is not None and f.reward * f.score < 0]
        assert 0 < len(flipped) < len(goods)  # some flipped, the heard score kept

    class ValuesOnly:
        label = "values only"

        def __call__(self, good):
            return 0.5 if good else None

    record = SignFlipTrainer(ValuesOnly(), 1.0).feedback(True)
    assert (record.reward, record.score) == (-0.5, 0.5)
    assert SignFlipTrainer(ValuesOnly(), 1.0).feedback(False).reward is None
