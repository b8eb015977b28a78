"""Simulated trainers that behave like people (voicereward.rl.human): their consistency,
silence and reaction delay are as configured, they say nothing new while speaking, their
draws follow the seed, and what the pipeline did not understand reaches the learner as None."""

import numpy as np
import pytest

from tests.rl_helpers import PHRASES, SCORES
from voicereward.errors import UserError
from voicereward.rl.feedback import OracleTrainer, SignFlipTrainer, TextTrainer
from voicereward.rl.human import HumanModel, SimulatedHuman, Utterance, human_trainer

DRAWS = 5000
APART = 100.0  # seconds between step ends: never busy (delays are a few seconds at most)


def watch_all(human, goods, spacing=APART):
    """The person watches steps ending every ``spacing`` s; their answers, one per step."""
    return [human.watch(i, bool(good), (i + 1) * spacing) for i, good in enumerate(goods)]


def goods(n=DRAWS, seed=0):
    return np.random.default_rng(seed).random(n) < 0.5


def test_the_default_person_is_the_oracle_with_a_delay():
    human = SimulatedHuman()
    said = watch_all(human, goods(200))
    assert all(u is not None for u in said)
    assert [u.value for u in said] == [OracleTrainer()(g) for g in goods(200)]
    assert [u.intended_good for u in said] == list(goods(200))
    assert [u.about_step for u in said] == list(range(200))
    assert "oracle" in human.label and "100% of signs right" in human.label


@pytest.mark.parametrize("consistency", [0.0, 0.7, 0.8, 1.0])
def test_the_share_of_right_signs_is_the_consistency(consistency):
    human = human_trainer(OracleTrainer(), consistency=consistency, seed=1)
    truth = goods()
    said = watch_all(human, truth)
    right = np.array([u.intended_good == g for u, g in zip(said, truth, strict=True)])
    assert right.mean() == pytest.approx(consistency, abs=0.025)
    # the value spoken is the intended sign's, not the truth's
    assert all(np.sign(u.value) == (1 if u.intended_good else -1) for u in said)


@pytest.mark.parametrize("silence", [0.0, 0.3, 0.6])
def test_the_share_of_silent_free_steps_is_the_silence(silence):
    said = watch_all(human_trainer(OracleTrainer(), silence=silence, seed=2), goods())
    assert np.mean([u is None for u in said]) == pytest.approx(silence, abs=0.025)


@pytest.mark.parametrize(
    "delays", [{}, {"delay_shift": 0.5, "delay_shape": 4.0, "delay_scale": 0.1}]
)
def test_the_reaction_delay_has_the_configured_distribution(delays):
    model = HumanModel(**delays)
    said = watch_all(SimulatedHuman(model, seed=3), goods())
    delay = np.array([u.onset - (i + 1) * APART for i, u in enumerate(said)])
    assert model.mean_delay == pytest.approx(
        model.delay_shift + model.delay_shape * model.delay_scale
    )
    assert delay.mean() == pytest.approx(model.mean_delay, abs=0.02)
    assert delay.std() == pytest.approx(np.sqrt(model.delay_shape) * model.delay_scale, rel=0.05)
    assert delay.min() >= model.delay_shift
    assert HumanModel().mean_delay == pytest.approx(0.8)


def test_nothing_new_starts_while_the_person_is_speaking():
    model = HumanModel(speech_seconds=1.0)
    human = SimulatedHuman(model, seed=4)
    said = watch_all(human, goods(2000), spacing=0.25)
    busy_until = -np.inf
    for i, utterance in enumerate(said):
        end = (i + 1) * 0.25
        if end < busy_until:
            assert utterance is None, f"step {i} spoken over the utterance before it"
        else:
            assert utterance is not None  # free and never silent: it speaks
            assert utterance.onset >= end
            busy_until = utterance.onset + model.speech_seconds
    spoken = [u for u in said if u is not None]
    assert 100 < len(spoken) < 2000 / 4  # about one step in (0.8 + 1.0) / 0.25 gets feedback
    onsets = np.array([u.onset for u in spoken])
    assert np.all(np.diff(onsets) >= model.speech_seconds)


def test_the_streams_are_apart_so_one_rate_does_not_move_the_others_draws():
    truth = goods(1000)
    quiet = watch_all(human_trainer(OracleTrainer(), 0.8, 0.5, seed=5), truth)
    talkative = watch_all(human_trainer(OracleTrainer(), 0.8, 0.0, seed=5), truth)
    both = [(q, t) for q, t in zip(quiet, talkative, strict=True) if q is not None]
    assert 400 < len(both) < 600
    assert all(q == t for q, t in both)  # same sign and same delay where both spoke
    sloppy = watch_all(human_trainer(OracleTrainer(), 0.5, 0.0, seed=5), truth)
    assert [s.onset for s in sloppy] == [t.onset for t in talkative]


def test_reseed_restarts_the_draws_and_the_spoken_trainers():
    def person(seed):
        return human_trainer(TextTrainer(SCORES.__getitem__, PHRASES, seed), 0.7, 0.3, seed)

    truth = goods(500)
    first = watch_all(person(6), truth)
    human = person(7)
    watch_all(human, goods(300, seed=9), spacing=0.1)  # other draws
    while human.watch(0, True, 99.5) is None:  # and busy at the first step to come
        pass
    assert human.busy(APART)
    human.reseed(6)
    assert not human.busy(APART)
    assert watch_all(human, truth) == first
    assert watch_all(person(7), truth) != first


class Deaf:
    """A speaking trainer whose negative phrases the pipeline never understands."""

    label = "deaf to corrections"

    def __init__(self):
        self.heard = []

    def __call__(self, good):
        self.heard.append(good)
        return 0.9 if good else None


def test_a_value_not_understood_is_an_utterance_with_no_value():
    speak = Deaf()
    human = SimulatedHuman(HumanModel(speech_seconds=2.0), speak, seed=8)
    utterance = human.watch(0, False, 1.0)
    assert isinstance(utterance, Utterance)
    assert utterance.value is None and utterance.intended_good is False
    assert speak.heard == [False]  # spoken with the intended sign
    assert human.watch(1, True, utterance.onset + 1.0) is None  # and it took time to say
    later = human.watch(2, True, utterance.onset + 2.0)
    assert later.value == 0.9 and later.about_step == 2
    assert "deaf to corrections" in human.label


def test_the_sign_flip_trainer_is_a_setting_of_consistency():
    # SignFlipTrainer(oracle, 0.2) flips a fifth of the values; a person of consistency 0.8
    # means the wrong sign as often
    truth = goods()
    flips = SignFlipTrainer(OracleTrainer(), 0.2, seed=0)
    flipped = np.mean([np.sign(flips(g)) != (1 if g else -1) for g in truth])
    said = watch_all(human_trainer(OracleTrainer(), consistency=0.8, seed=0), truth)
    wrong = np.mean([u.intended_good != g for u, g in zip(said, truth, strict=True)])
    assert flipped == pytest.approx(0.2, abs=0.025) and wrong == pytest.approx(0.2, abs=0.025)


def test_human_trainer_builds_the_person_and_refuses_bad_settings():
    human = human_trainer("oracle", 0.9, 0.3, seed=1, delay_shift=0.1, speech_seconds=0.5)
    assert isinstance(human.speak, OracleTrainer)
    assert human.model == HumanModel(0.9, 0.3, 0.1, 2.0, 0.25, 0.5)
    assert "90% of signs right" in human.label and "30% of free steps silent" in human.label
    with pytest.raises(UserError, match="unknown human model settings"):
        human_trainer("oracle", delay=1.0)
    with pytest.raises(UserError, match="unknown trainer"):
        human_trainer("telepathy")


@pytest.mark.parametrize(
    "kwargs",
    [
        {"consistency": 1.1},
        {"consistency": -0.1},
        {"silence": 1.0},
        {"silence": -0.1},
        {"delay_shift": -0.1},
        {"delay_shape": 0.0},
        {"delay_scale": -1.0},
        {"speech_seconds": -1.0},
    ],
)
def test_a_bad_model_is_refused(kwargs):
    with pytest.raises(UserError):
        HumanModel(**kwargs)
