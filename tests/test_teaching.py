"""The learners that learn from feedback, the teaching loop and the teaching study."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from voicereward.experiments.store import ResultStore
from voicereward.experiments.teach import (
    NONE_TRAINER,
    TRAINERS,
    TeachCell,
    TeachPlan,
    default_plan,
    plan_keys,
    run_teach,
)
from voicereward.rl.credit import DEFAULT_SPEECH_WINDOW, CreditWindow
from voicereward.rl.dqn import QNetwork
from voicereward.rl.env import ImageConfig, TableTaskConfig, load_images
from voicereward.rl.feedback_replay import FeedbackReplay
from voicereward.rl.human import HumanModel, SimulatedHuman
from voicereward.rl.policy_shaping import PolicyShapingLearner
from voicereward.rl.tamer import TamerLearner
from voicereward.rl.teaching import LEARNER_MIN_CONFIDENCE, TeachConfig, teach

TINY = ImageConfig(train_per_class=20, test_per_class=10, nuisance=0.0)


@pytest.fixture(scope="module")
def tiny_images():
    return load_images(TINY)


def tiny_config(learner: str, mode: str = "none", **fields) -> TeachConfig:
    task = TableTaskConfig(images=TINY, reward_mode=mode)
    return TeachConfig(learner=learner, task=task, **fields)


@pytest.mark.parametrize("learner", ["tamer", "shaping"])
def test_each_feedback_learner_learns_every_state_from_exact_feedback(learner, tiny_images):
    converged = []
    for seed in range(3):
        config = tiny_config(learner, feedback_budget=150, seed=seed)
        result = teach(config, SimulatedHuman(HumanModel(), seed=seed), tiny_images)
        assert result.spoken == 150 and result.given == 150
        converged.append(result.converged)
    assert sum(converged) >= 2, converged


def test_the_papers_dqn_does_not_learn_from_150_feedbacks_alone(tiny_images):
    """The contrast the issue starts from: r + f with no reward to learn from."""
    config = tiny_config("dqn", feedback_budget=150, seed=0)
    result = teach(config, SimulatedHuman(HumanModel(), seed=0), tiny_images)
    assert result.spoken == 150
    assert not result.converged


def test_feedback_against_the_right_action_teaches_the_wrong_one(tiny_images):
    """The channel is used: a person who always says the opposite is learned from too."""
    config = tiny_config("shaping", feedback_budget=100, seed=0)
    result = teach(config, SimulatedHuman(HumanModel(consistency=0.0), seed=0), tiny_images)
    assert max(result.per_state_accuracy.values()) < 0.5


def test_policy_shaping_estimates_a_careless_person_as_less_consistent(tiny_images):
    estimates = {}
    for consistency in (1.0, 0.7):
        config = tiny_config("shaping", feedback_budget=150, seed=1)
        human = SimulatedHuman(HumanModel(consistency=consistency), seed=1)
        estimates[consistency] = teach(config, human, tiny_images).consistency
    assert estimates[1.0] > 0.9
    assert estimates[0.7] < estimates[1.0] - 0.05


def test_a_silent_person_teaches_nothing_and_the_run_ends(tiny_images):
    config = tiny_config("tamer", feedback_budget=0, seed=0, max_episodes=50)
    result = teach(config, SimulatedHuman(HumanModel(), seed=0), tiny_images)
    assert result.spoken == 0 and result.given == 0


def test_a_run_is_the_same_for_the_same_seed(tiny_images):
    config = tiny_config("shaping", feedback_budget=30, seed=4)
    first = teach(config, SimulatedHuman(HumanModel(silence=0.3), seed=4), tiny_images)
    again = teach(config, SimulatedHuman(HumanModel(silence=0.3), seed=4), tiny_images)
    assert first.evaluations == again.evaluations
    assert first.steps == again.steps


def test_not_understood_feedback_is_spoken_but_not_given(tiny_images):
    class Mumbles:
        label = "a pipeline that abstains on every other clip"

        def __init__(self):
            self.calls = 0

        def __call__(self, good):
            self.calls += 1
            return None if self.calls % 2 else (1.0 if good else -1.0)

    config = tiny_config("tamer", feedback_budget=20, seed=0)
    result = teach(config, SimulatedHuman(HumanModel(), Mumbles(), seed=0), tiny_images)
    assert result.spoken == 20 and result.not_understood == 10 and result.given == 10


def test_tamer_rl_learns_with_the_reward_and_stops_at_convergence(tiny_images):
    config = tiny_config(
        "tamer", "table1", feedback_budget=60, seed=0, stop_at_convergence=True, max_episodes=3000
    )
    result = teach(config, SimulatedHuman(HumanModel(), seed=0), tiny_images)
    assert result.converged
    assert result.first_convergence()["steps"] == result.steps


def test_the_feedback_arrives_after_the_utterance_and_its_recognition(tiny_images):
    config = tiny_config("shaping", feedback_budget=5, seed=0, recognition_seconds=0.3)
    result = teach(config, SimulatedHuman(HumanModel(), seed=0), tiny_images)
    model = HumanModel()
    assert all(d >= model.delay_shift for d in result.delays)
    assert result.summary()["mean_delay"] == pytest.approx(np.mean(result.delays))


def test_the_learners_fit_a_replayed_feedback():
    inputs = QNetwork().preprocess(torch.zeros(4, 128, 170, 3, dtype=torch.uint8))
    inputs[2:] += 1.0  # two looks: images 0-1 and images 2-3
    for learner in (TamerLearner(inputs), PolicyShapingLearner(inputs)):
        for _ in range(10):
            learner.feedback([0], [1], 1.0, [1.0])
            learner.feedback([2], [1], -1.0, [1.0])
        scores = learner.scores(inputs)
        assert int(scores[0].argmax()) == 1
        assert int(scores[2].argmax()) != 1


def test_the_replay_always_holds_the_newest_samples_in_a_batch():
    replay = FeedbackReplay(capacity=100, seed=0)
    for i in range(50):
        replay.add([i], [0], 1.0, [1.0])
    for _ in range(20):
        obs, *_ = replay.sample(8, newest=2)
        assert {48, 49} <= set(obs.tolist())
        assert len(set(obs.tolist())) == 8


def test_the_speech_window_credits_the_step_meant_most():
    ends = np.array([1.0, 2.0, 3.0])
    weights = DEFAULT_SPEECH_WINDOW.event_weights(ends, 2.0 + 0.8)
    assert weights.sum() == pytest.approx(1.0)
    assert int(weights.argmax()) == 1 and weights[2] == 0  # the future gets nothing
    flat = CreditWindow("uniform", 0.25, 1.75)
    assert flat.event_weights(ends, 2.0 + 0.5)[:2] == pytest.approx([0.5, 0.5])


def test_the_study_keys_differ_per_cell_and_seed():
    plan = default_plan(runs=3)
    sources = {
        name: dataclasses.replace(_Source(), fingerprint={"trainer": name})
        for name in {c.trainer for c in plan.cells} - {NONE_TRAINER}
    }
    keys = [k for pairs in plan_keys(plan, TeachConfig(), sources).values() for _, k in pairs]
    assert len(keys) == len(set(keys)) == 3 * len(plan.cells)


def test_the_learners_gate_is_lower_than_the_librarys_and_used_where_learners_listen():
    """A feedback learner is taught through the gate of LEARNER_MIN_CONFIDENCE (the study's
    voice-learner people, the live page with --learner shaping|tamer); the paper's DQN and
    to_reward keep the library's calibrated gate."""
    from voicereward.live.teacher import listener_gate
    from voicereward.reward.calibration import default_calibrator

    assert 0.5 < LEARNER_MIN_CONFIDENCE < default_calibrator().min_confidence
    assert listener_gate("shaping") == listener_gate("tamer") == LEARNER_MIN_CONFIDENCE
    assert listener_gate("dqn") == "calibrated"
    plan = default_plan(runs=1)
    budgets = {(c.learner, c.trainer): c.budget for c in plan.cells}
    for learner in ("shaping", "tamer"):
        assert budgets[learner, "voice-learner"] == budgets[learner, "voice"]
        assert budgets[learner, "voice-learner-10db"] == budgets[learner, "voice-10db"]
    assert TRAINERS["voice-learner"].min_confidence == LEARNER_MIN_CONFIDENCE
    assert TRAINERS["voice"].min_confidence == "calibrated"


@dataclasses.dataclass
class _Source:
    fingerprint: dict = dataclasses.field(default_factory=dict)


def test_the_study_stores_its_runs_and_resumes(tmp_path, tiny_images):
    base = TeachConfig(task=TableTaskConfig(images=TINY, reward_mode="none"))
    plan = TeachPlan((TeachCell("shaping", "none", "oracle", budget=10),), runs=2)
    with ResultStore(tmp_path / "runs.sqlite") as store:
        first = run_teach(plan, store, base, workers=1)
        again = run_teach(plan, store, base, workers=1)
    assert first.computed == 2 and again.computed == 0
    (records,) = again.records.values()
    assert [r.seed for r in records] == [0, 1]
    assert all(r.summary["spoken"] == 10 for r in records)
