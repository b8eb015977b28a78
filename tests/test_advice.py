"""Advice (issue 30, voicereward.rl.advice): the rule from a correction to the actions it
names, the simulated person's corrections (always naming the right action), the learners
moving toward what they are advised, a person whose advice misleads slowing learning (the
channel is used), and nothing changed for a person who gives no advice."""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json

import numpy as np
import pytest
import torch

from tests.rl_helpers import PHRASES, SCORES
from voicereward.errors import UserError
from voicereward.experiments.sources import FeedbackSource
from voicereward.experiments.teach import (
    TRAINERS,
    TeachCell,
    advice_plan,
    advice_voice_plan,
    build_sources,
    default_plan,
    human_fields,
    plan_keys,
    run_key,
)
from voicereward.experiments.teach_report import compare
from voicereward.language.intent import DIRECTIONS
from voicereward.rl.advice import (
    LEVELS,
    advised_actions,
    correction_for,
    decode_sets,
    encode_set,
    misleading_correction,
)
from voicereward.rl.dqn import QNetwork
from voicereward.rl.env import ACTIONS, ImageConfig, TableTaskConfig, load_images
from voicereward.rl.feedback import OracleTrainer, TextTrainer, VoiceTrainer, record_of
from voicereward.rl.human import CORRECTION_PHRASES, HumanModel, SimulatedHuman
from voicereward.rl.policy_shaping import PolicyShapingLearner
from voicereward.rl.tamer import TamerLearner
from voicereward.rl.teaching import TeachConfig, shaping_value, teach

DD, D, K, U, UU = range(5)  # downdown, down, keep, up, upup

TABLE = {
    # direction: the advised set after each last action (downdown, down, keep, up, upup)
    "raise": [{U, UU}] * 5,
    "lower": [{DD, D}] * 5,
    "other_way": [{U, UU}, {U, UU}, None, {DD, D}, {DD, D}],
    "more": [{DD}, {DD}, None, {UU}, {UU}],
    "less": [{D, K}, {K}, None, {K}, {K, U}],
}


@pytest.mark.parametrize("direction", DIRECTIONS)
def test_advised_actions_for_every_direction_and_last_action(direction):
    for last, expected in enumerate(TABLE[direction]):
        got = advised_actions("correction", direction, last)
        assert got == (None if expected is None else frozenset(expected)), (direction, last)


def test_hold_is_keep_and_evaluations_name_no_action():
    for last in range(len(ACTIONS)):
        assert advised_actions("hold", None, last) == frozenset({K})
        for intent in ("praise", "criticism", "none"):
            assert advised_actions(intent, None, last) is None
        assert advised_actions("correction", None, last) is None  # direction not heard


def test_the_levels_are_the_tasks_and_bad_advice_is_refused():
    assert LEVELS == TableTaskConfig().action_levels
    with pytest.raises(UserError, match="unknown intent"):
        advised_actions("shout", None, 0)
    with pytest.raises(UserError, match="unknown advice"):
        advised_actions("correction", "sideways", 0)
    with pytest.raises(UserError, match="action index"):
        advised_actions("correction", "raise", 5)


def test_the_persons_correction_always_names_the_right_action_and_never_the_wrong_one():
    for action, optimal in itertools.product(range(5), repeat=2):
        intent, advice = correction_for(action, optimal)
        if action == optimal:
            assert (intent, advice) == ("praise", None)
            continue
        advised = advised_actions(intent, advice, action)
        assert advised is not None and optimal in advised, (action, optimal, advice)
        assert action not in advised
        misleading = advised_actions(*misleading_correction(action, optimal), action)
        assert misleading and optimal not in misleading, (action, optimal)


def test_the_corrections_a_person_says():
    assert correction_for(U, DD) == ("correction", "other_way")
    assert correction_for(U, UU) == ("correction", "more")
    assert correction_for(UU, U) == ("correction", "less")
    assert correction_for(K, U) == ("correction", "raise")
    assert correction_for(K, DD) == ("correction", "lower")
    assert correction_for(U, K) == ("hold", None)
    assert correction_for(DD, D) == ("correction", "less")


def test_a_set_survives_the_replays_action_field():
    for r in range(1, 6):
        for chosen in itertools.combinations(range(5), r):
            code = torch.tensor([encode_set(frozenset(chosen), 5), 3])
            masks = decode_sets(code, 5)
            assert set(torch.nonzero(masks[0])[:, 0].tolist()) == set(chosen)
            assert masks[1].tolist() == [False, False, False, True, False]


# --- the learners -------------------------------------------------------------------------


def two_looks() -> torch.Tensor:
    inputs = QNetwork().preprocess(torch.zeros(4, 128, 170, 3, dtype=torch.uint8))
    inputs[2:] += 1.0  # images 0-1 and images 2-3 look different
    return inputs


@pytest.mark.parametrize("make", [TamerLearner, PolicyShapingLearner])
def test_a_learner_given_advice_moves_toward_the_advised_action(make):
    """Advice on image 0 (the robot took ``taken``) makes the advised action the learner's
    choice there, which criticism of ``taken`` alone cannot; advice on image 2 ("lower",
    two actions) makes one of those two its choice there."""
    torch.manual_seed(0)
    learner = make(two_looks())
    cases = [(0, U, "hold", None, {K}), (2, K, "correction", "lower", {DD, D})]
    for _ in range(6):
        for image, taken, intent, advice, _ in cases:
            advised = advised_actions(intent, advice, taken)
            learner.feedback([image], [taken], -1.0, [1.0], advised=[advised])
    scores = learner.scores(two_looks())
    for image, _, _, _, right in cases:
        assert int(scores[image].argmax()) in right, (image, scores[image])


def test_advice_that_says_nothing_about_a_step_is_the_criticism_it_also_is():
    for make in (TamerLearner, PolicyShapingLearner):
        results = []
        for advised in (None, [None]):
            torch.manual_seed(0)
            learner = make(two_looks())
            for _ in range(2):
                kwargs = {} if advised is None else {"advised": advised}
                learner.feedback([0], [U], -1.0, [1.0], **kwargs)
            results.append(learner.scores(two_looks()))
        assert torch.equal(*results)


def test_policy_shaping_counts_a_set_as_weaker_evidence_than_one_action():
    torch.manual_seed(0)
    learner = PolicyShapingLearner(two_looks())
    for _ in range(8):
        learner.feedback([0], [K], -1.0, [1.0], advised=[frozenset({DD, D})])
    p = learner.probabilities(two_looks())[0]
    # toward the posterior that the right action is one of the two, at the prior C = 0.8:
    # 0.8 * 2 / (0.8 * 2 + 0.2 * 3) = 0.73, not toward "each of them is the right one"
    assert float(p[DD] + p[D]) > 0.6
    assert float(p[DD]) < 0.5 and float(p[D]) < 0.5


# --- the simulated person -----------------------------------------------------------------

APART = 100.0
OLD_DRAWS = [
    (100.943197451855, False, -1.0),
    (200.379356568127, True, 1.0),
    (300.373250445388, True, 1.0),
    None,
    (501.198760572746, False, -1.0),
    (600.572041039601, False, -1.0),
    (700.623503457855, False, -1.0),
    None,
    (900.900969309194, True, 1.0),
    None,
    (1100.548760388356, False, -1.0),
    None,
]
"""What ``SimulatedHuman(HumanModel(consistency=0.8, silence=0.3), seed=3)`` said before
corrections existed (commit 52d8828), for the steps of ``default_rng(0).random(12) < 0.5``."""


def test_a_person_without_corrections_draws_as_before():
    truth = np.random.default_rng(0).random(12) < 0.5
    for share, kwargs in ((0.0, {}), (0.0, {"action": U, "optimal": K}), (0.5, {})):
        human = SimulatedHuman(
            HumanModel(consistency=0.8, silence=0.3, correction_share=share), seed=3
        )
        said = [human.watch(i, bool(g), (i + 1) * APART, **kwargs) for i, g in enumerate(truth)]
        got = [None if u is None else (u.onset, u.intended_good, u.value) for u in said]
        assert len(got) == len(OLD_DRAWS)
        for g, old in zip(got, OLD_DRAWS, strict=True):
            assert (g is None) == (old is None)
            if g is not None:
                assert g[0] == pytest.approx(old[0], abs=1e-9) and g[1:] == old[1:]
        assert all(u is None or u.intent in ("praise", "criticism") for u in said)


def test_a_correcting_person_says_the_same_steps_and_names_the_right_action():
    rng = np.random.default_rng(1)
    actions, optimal = rng.integers(5, size=2000), rng.integers(5, size=2000)
    model = HumanModel(consistency=0.8, silence=0.3)

    def said(share: float, adversarial: bool = False):
        person = SimulatedHuman(
            dataclasses.replace(model, correction_share=share, advice_adversarial=adversarial),
            seed=4,
        )
        return [
            person.watch(i, bool(a == o), (i + 1) * APART, int(a), int(o))
            for i, (a, o) in enumerate(zip(actions, optimal, strict=True))
        ]

    plain, half, lying = said(0.0), said(0.5), said(1.0, adversarial=True)
    assert [u is None for u in plain] == [u is None for u in half]
    assert all(
        p is None or (p.onset, p.intended_good) == (h.onset, h.intended_good)
        for p, h in zip(plain, half, strict=True)
    )
    advice = [
        (u, int(a), int(o))
        for u, a, o in zip(half, actions, optimal, strict=True)
        if u is not None and u.intent in ("correction", "hold")
    ]
    bad = sum(u is not None and not u.intended_good for u in half)
    assert 0.4 < len(advice) / bad < 0.6
    for u, a, o in advice:
        named = advised_actions(u.intent, u.advice, a)
        assert u.value == -1.0 and u.text in CORRECTION_PHRASES[u.intent, u.advice]
        # a wrong action is corrected only when judged right, so toward the right action; a
        # right action only when misjudged (the 1 - consistency), so away from it
        assert (o in named) == (a != o), (u, a, o)
    assert 0 < sum(a == o for _, a, o in advice) < sum(a != o for _, a, o in advice)
    for u, a, o in zip(lying, actions, optimal, strict=True):
        if u is not None and u.intent in ("correction", "hold"):
            assert o not in advised_actions(u.intent, u.advice, int(a))


def test_corrections_need_a_trainer_that_can_say_them():
    model = HumanModel(correction_share=0.5)
    assert "corrections" in SimulatedHuman(model, OracleTrainer()).label
    with pytest.raises(UserError, match="cannot speak corrections"):
        SimulatedHuman(model, TextTrainer(SCORES.__getitem__, PHRASES, 0))
    with pytest.raises(UserError, match="correction_share"):
        HumanModel(correction_share=1.5)


def test_the_hook_takes_what_a_speaking_trainer_heard():
    class Hears:
        label = "a trainer that hears every correction as 'less'"

        def __call__(self, good):
            return 1.0 if good else -1.0

        def correction(self, intent, advice, text):
            return (-0.5, "correction", "less")

    person = SimulatedHuman(HumanModel(correction_share=1.0), Hears(), seed=0)
    u = person.watch(0, False, 1.0, action=U, optimal=K)
    assert (u.value, u.intent, u.advice) == (-0.5, "correction", "less")
    assert u.text in CORRECTION_PHRASES["hold", None]


def heard_as(readings: dict[str, tuple]):
    """A stand-in pipeline: the 'audio' is the text; each text's (reward, intent, advice)."""

    def listen(text):
        reward, intent, advice = readings[text]
        record = record_of(reward, text, reward, "fake asr", "fake sentiment")
        return dataclasses.replace(record, intent=intent, advice=advice)

    return listen


def test_a_voice_passes_on_what_the_pipeline_heard_of_a_correction():
    """The spoken correction reaches the learner as the pipeline read it: a direction misheard
    stays misheard, and one the gate abstained on reaches it as nothing (no advice either)."""
    readings = {
        text: (-0.4, "correction", "less") for pool in CORRECTION_PHRASES.values() for text in pool
    }
    readings["hold it"] = (None, "hold", None)  # heard, but the gate was unsure
    trainer = VoiceTrainer(lambda text, voice: text, heard_as(readings), PHRASES, ["v"], 0, {}, {})
    person = SimulatedHuman(HumanModel(correction_share=1.0), trainer, seed=3)
    said = [person.watch(i, False, 2.0 * i, action=U, optimal=K) for i in range(40)]
    said = [u for u in said if u is not None]
    assert {u.text for u in said} >= {"hold it", "stay there"}  # hold: it should have kept still
    for u in said:
        if u.text == "hold it":
            assert (u.value, u.intent, u.advice) == (None, None, None)
        else:
            assert (u.value, u.intent, u.advice) == (-0.4, "correction", "less")
    assert set(trainer.corrections) == {("v", u.text) for u in said}  # each clip heard once


def test_a_voice_without_corrections_or_records_is_refused_clearly():
    model = HumanModel(correction_share=0.5)
    values_only = VoiceTrainer(lambda t, v: t, lambda a: -1.0, PHRASES, ["v"], 0, {})
    with pytest.raises(UserError, match="cannot speak corrections"):
        SimulatedHuman(model, values_only)  # made without a corrections memo
    asked = VoiceTrainer(lambda t, v: t, lambda a: -1.0, PHRASES, ["v"], 0, {}, {})
    person = SimulatedHuman(HumanModel(correction_share=1.0), asked, seed=0)
    with pytest.raises(UserError, match="Feedback record"):
        person.watch(0, False, 1.0, action=U, optimal=K)


def test_a_source_speaks_its_precomputed_corrections_without_the_pipeline():
    heard = {"v\thold it": [0.3, "hold", None], "v\tstay there": [None, None, None]}
    source = FeedbackSource(
        "voice", [(p.text, p.label) for p in PHRASES], ["v"], {}, {}, 0.0, heard
    )
    trainer = source.trainer(0)
    assert trainer.correction("hold", None, "hold it") == (0.3, "hold", None)
    assert trainer.correction("hold", None, "stay there") == (None, None, None)
    plain = dataclasses.replace(source, corrections=None).trainer(0)
    assert not plain.speaks_corrections


def test_the_spoken_advice_plan_keeps_the_evaluative_voice_cells_keys():
    """Share 0 of the spoken-advice study is the issue-29 clean-voice cell (the voice source
    without corrections); the correcting cells hear a source of their own."""
    plan = advice_voice_plan(runs=2, trainers=("voice",))
    assert {c.source_name for c in plan.cells} == {"voice", "voice+corrections"}
    both = {c.source_name for c in advice_voice_plan(runs=2).cells}
    assert both == {"voice", "voice+corrections", "voice-learner", "voice-learner+corrections"}
    voice = FeedbackSource("voice", fingerprint={"voice": 1})
    sources = {"voice": voice, "voice+corrections": FeedbackSource("voice", fingerprint={"c": 1})}
    keys = plan_keys(plan, TeachConfig(), sources)
    old = plan_keys(default_plan(runs=2), TeachConfig(), {t: voice for t in TRAINERS})
    for learner in ("shaping", "tamer"):
        assert (
            keys[TeachCell(learner, "none", "voice", budget=150)]
            == old[TeachCell(learner, "none", "voice", budget=150)]
        )
    every = [k for pairs in keys.values() for _, k in pairs]
    assert len(set(every)) == len(every)
    with pytest.raises(UserError, match="unknown trainer"):
        build_sources(dataclasses.replace(plan, cells=(TeachCell("shaping", "none", "nobody"),)))


# --- the teaching loop --------------------------------------------------------------------

TINY = ImageConfig(train_per_class=20, test_per_class=10, nuisance=0.0)


@pytest.fixture(scope="module")
def tiny_images():
    return load_images(TINY)


def tiny_run(learner: str, seed: int, images, budget: int, **human) -> dict:
    config = TeachConfig(
        learner=learner,
        feedback_budget=budget,
        seed=seed,
        task=TableTaskConfig(images=TINY, reward_mode="none"),
    )
    return teach(config, SimulatedHuman(HumanModel(**human), seed=seed), images).summary()


@pytest.mark.parametrize("learner", ["shaping", "tamer"])
def test_advice_against_the_right_action_slows_learning(learner, tiny_images):
    """The sanity check that the learners use the channel: the same person, every criticism
    a correction, right or pointing away from the right action. Misleading advice must
    leave the policy far worse after the same feedbacks, and its credit must fall mostly
    where it excludes the right action (and right advice's mostly where it names it)."""
    accuracy = {"right": [], "wrong": []}
    for seed in (0, 1):
        right = tiny_run(learner, seed, tiny_images, 40, correction_share=1.0)
        wrong = tiny_run(
            learner, seed, tiny_images, 40, correction_share=1.0, advice_adversarial=True
        )
        for name, result in (("right", right), ("wrong", wrong)):
            accuracy[name].append(np.mean(list(result["per_state_accuracy"].values())))
        assert not wrong["converged"]
        assert right["advice_credit"]["right"] > 3 * right["advice_credit"]["wrong"]
        assert wrong["advice_credit"]["wrong"] > 3 * wrong["advice_credit"]["right"]
    # TAMER still learns from the praise of right actions (and explores): less far apart
    assert np.mean(accuracy["wrong"]) < np.mean(accuracy["right"]) - 0.3, accuracy


def test_the_papers_dqn_takes_advice_as_a_shaping_term(tiny_images):
    result = tiny_run("dqn", 0, tiny_images, 20, correction_share=1.0)
    assert result["spoken"] == 20 and result["advice_credit"]["right"] > 0
    # the shaping term: +|value| where the taken action is advised, -|value| where not
    advised = [frozenset({K}), frozenset({U, UU}), None]
    assert shaping_value(-0.7, K, advised, 0) == pytest.approx(0.7)
    assert shaping_value(-0.7, K, advised, 1) == pytest.approx(-0.7)
    assert shaping_value(-0.7, K, advised, 2) == pytest.approx(-0.7)  # says nothing: its value
    assert shaping_value(0.4, D, None, 0) == pytest.approx(0.4)


# --- the study ----------------------------------------------------------------------------


def test_a_person_without_corrections_keeps_the_run_key_they_had():
    assert human_fields(HumanModel()) == {
        "consistency": 1.0,
        "silence": 0.0,
        "delay_shift": 0.3,
        "delay_shape": 2.0,
        "delay_scale": 0.25,
        "speech_seconds": 1.0,
    }
    config, fingerprint = TeachConfig(), {"kind": "oracle"}
    old = {
        "teach": dataclasses.asdict(config),
        "human": human_fields(HumanModel()),
        "feedback_source": fingerprint,
    }
    expected = hashlib.sha256(json.dumps(old, sort_keys=True, default=str).encode()).hexdigest()
    assert run_key(config, HumanModel(), fingerprint) == expected
    assert run_key(config, HumanModel(correction_share=0.5), fingerprint) != expected


def test_the_advice_plans_evaluative_cells_are_the_issue_29_runs():
    sources = {"oracle": TRAINERS["oracle"].source()}
    advice = plan_keys(advice_plan(runs=2), TeachConfig(), sources)
    names = [c.name for c in advice]
    assert len(set(names)) == len(names) == 8
    keys = [k for pairs in advice.values() for _, k in pairs]
    assert len(set(keys)) == len(keys)
    old_plan = default_plan(runs=2)
    old_sources = sources | {
        t: dataclasses.replace(sources["oracle"], fingerprint={"t": t})
        for t in {c.trainer for c in old_plan.cells} - {"oracle", "none"}
    }
    old = plan_keys(old_plan, TeachConfig(), old_sources)
    for learner in ("shaping", "tamer"):
        cell = TeachCell(learner, "none", "oracle", budget=150)
        assert advice[cell] == old[cell]


def test_the_report_tests_advice_against_evaluative_feedback_alone():
    def row(share, adversarial, feedbacks):
        ordered = sorted(feedbacks, key=lambda f: float("inf") if f is None else f)
        return {
            "cell": f"{share} {adversarial}",
            "learner": "shaping",
            "mode": "none",
            "trainer": "oracle",
            "optimizer": "adam",
            "nuisance": 0.0,
            "correction_share": share,
            "advice_adversarial": adversarial,
            "runs": len(feedbacks),
            "reached": sum(f is not None for f in feedbacks),
            "feedbacks_raw": feedbacks,
            "feedbacks_to_convergence": [None, ordered[len(ordered) // 2], None],
        }

    base = row(0.0, False, [40, 45, 50, 45, 60, 40, 45, 55, None, 50])
    fast = row(1.0, False, [15, 20, 20, 15, 25, 20, 20, 15, 20, 20])
    slow = row(0.5, False, [35, 40, 45, 40, 50, 35, 40, 50, 45, 45])
    lying = row(1.0, True, [None] * 10)
    tests = {t["cell"]: t for t in compare([base, fast, slow, lying])}
    assert tests[fast["cell"]]["target_met"]
    assert not tests[slow["cell"]]["target_met"]  # faster, but not twice as fast
    assert tests[lying["cell"]]["mann_whitney_p_more_feedbacks"] < 0.01
