"""The default sentiment model: its generated training set (no leakage), weights, metadata."""

from __future__ import annotations

import json

import pytest

from voicereward.files import file_sha256
from voicereward.language import load_sentiment
from voicereward.language.base import STUDENT_PATH, SentimentModelError
from voicereward.language.student import StudentModel
from voicereward.language.training import head as sentiment_train
from voicereward.language.training import student, utterances
from voicereward.text import normalize


@pytest.fixture(scope="module")
def examples():
    return student.training_examples()[0]


def test_no_evaluation_text_reaches_training(examples):
    lists = student.evaluation_lists()
    assert set(lists) == {"dataset", "heldout", "task_feedback"}
    evaluation = {normalize(t.text) for texts in lists.values() for t in texts}
    assert len(evaluation) > 400
    multiword = [p for p in evaluation if " " in p]
    for example in examples:
        assert example.text not in evaluation
        padded = f" {example.text} "
        assert not any(f" {phrase} " in padded for phrase in multiword), example.text


def test_development_lists_are_disjoint_from_evaluation_and_not_trained_on(examples):
    evaluation = sentiment_train.Exclusions.of_all(
        *([t.text for t in texts] for texts in student.evaluation_lists().values())
    )
    development = student.development_lists()
    later = ("dev2", "dev3", "dev4", "dev5", "dev6")
    assert set(development) == {"dev", *later}
    assert all(len(development[name]) >= 150 for name in later)
    texts = [t.text for dev in development.values() for t in dev]
    exact = {normalize(t.text) for texts in student.evaluation_lists().values() for t in texts}
    assert not exact & {normalize(t) for t in texts}
    # The later lists were filtered by the training rule too: no evaluation phrase inside.
    for name in later:
        assert not [t.text for t in development[name] if evaluation.excludes(t.text)], name
    trained = {e.text for e in examples}
    assert not trained & {normalize(t) for t in texts}


def test_the_generator_would_produce_evaluation_texts_without_the_exclusion():
    # The premise of the test above: the exclusion really removes something.
    excluded = utterances.generate(student.student_exclusions().excludes).excluded
    unfiltered = {u.text for u in utterances.generate().utterances}
    assert excluded > 50
    assert "nope" in unfiltered and "no way" in unfiltered


def test_exclusions_of_all_drop_phrases_inside_texts_but_keep_single_words():
    rule = sentiment_train.Exclusions.of_all(["Nailed it", "Good"], ["Not great"])
    assert rule.excludes("nailed it") and rule.excludes("You really NAILED it!")
    assert rule.excludes("good") and rule.excludes("that was not great at all")
    assert not rule.excludes("good move") and not rule.excludes("not greatly")


def test_training_set_covers_every_kind_and_label(examples):
    kinds = {(e.kind, e.label) for e in examples}
    for kind in ("praise", "idiom", "hedge", "exclamation"):
        assert (kind, 1) in kinds
    for kind in ("criticism", "correction", "retry", "idiom", "hedge", "exclamation"):
        assert (kind, -1) in kinds
    assert ("negated", 1) in kinds and ("negated", -1) in kinds and ("neutral", 0) in kinds
    assert all(e.text == normalize(e.text) for e in examples)
    assert len({e.text for e in examples}) == len(examples)


def test_negated_praise_is_criticism_and_negated_criticism_praise(examples):
    labels = {e.text: e.label for e in examples if e.kind == "negated"}
    assert labels["that was not splendid"] == -1
    assert labels["not messy at all"] == 1


def test_the_same_word_takes_its_label_from_the_frame(examples):
    # The fourth and fifth rounds' contrasts: a word that judges in one frame judges nothing,
    # or the opposite, in another, so that no single word decides the sign.
    labels = {e.text: e.label for e in examples}
    assert labels["it is level now"] == 1 and labels["hold your corner level with mine"] == -1
    assert labels["it hardly wobbled"] == 1 and labels["it nearly wobbled"] == -1
    assert labels["barely level"] == -1 and labels["dead flat"] == 1
    assert labels["it is too slow"] == -1 and labels["the room is too warm"] == 0
    assert labels["never jerk it like that"] == -1
    assert labels["again but smoother"] == -1 and labels["let me get a firmer hold"] == 0


def test_generation_is_deterministic():
    first, second = utterances.generate(seed=3), utterances.generate(seed=3)
    assert first.utterances == second.utterances
    assert first.utterances != utterances.generate(seed=4).utterances


def test_surface_variants_collapse_under_normalisation():
    generated = utterances.generate()
    assert generated.variants_collapsed > 1000  # capitalised / punctuated / filler variants


def test_metadata_describes_the_committed_weights():
    meta = json.loads(STUDENT_PATH.with_suffix(".json").read_text())
    assert meta["weights_path"] == STUDENT_PATH.name
    assert meta["hyperparameters"]["trained_layers"] == student.TRAINED_LAYERS
    assert meta["hyperparameters"]["member_seeds"] == list(student.MEMBER_SEEDS)
    stats = student.training_examples(meta["hyperparameters"]["seed"])[1]
    assert meta["training_set"]["utterances"] == stats["utterances"]
    assert meta["training_set"]["counts"] == stats["counts"]
    for name, entry in meta["training_set"]["evaluation_lists"].items():
        path = {
            "dataset": sentiment_train.corpora.DATASET_PATH,
            "heldout": sentiment_train.HELDOUT_PATH,
            "task_feedback": sentiment_train.TASK_FEEDBACK_PATH,
        }[name]
        assert entry["sha256"] == file_sha256(path)


def test_committed_accuracies_are_what_the_shipped_model_measures():
    meta = json.loads(STUDENT_PATH.with_suffix(".json").read_text())
    model = load_sentiment()
    for name, texts in student.evaluation_lists().items():
        scores = model.score_batch([t.text for t in texts])
        measured = sentiment_train.accuracy(scores, [t.label for t in texts])
        assert meta["accuracy"][name] == pytest.approx(measured, abs=1e-9), name


def test_wrong_weights_file_is_a_clear_error(tmp_path):
    import torch
    from safetensors.torch import save_file

    with pytest.raises(SentimentModelError, match="not found"):
        StudentModel(weights_path=tmp_path / "none.safetensors")
    bogus = tmp_path / "bogus.safetensors"
    save_file({"weight": torch.zeros(3, 4)}, str(bogus))
    with pytest.raises(SentimentModelError, match="not a student model"):
        StudentModel(weights_path=bogus)


def test_teacher_labels_are_written_resumably(tmp_path):
    class Teacher:
        calls: list[list[str]] = []

        def probabilities(self, texts):
            import torch

            self.calls.append(list(texts))
            return torch.tensor([[0.2, 0.3, 0.5]] * len(texts))

    path = tmp_path / "labels.csv"
    teacher = Teacher()
    assert student.label_with_teacher(["Good job", "uh, good job", "Bad"], teacher, path) == 2
    assert student.label_with_teacher(["good job", "Too far"], teacher, path) == 1
    assert teacher.calls == [["good job", "bad"], ["too far"]]
    labels = student.read_teacher_labels(path)
    assert labels == {t: [0.2, 0.3, 0.5] for t in ("good job", "bad", "too far")}


def test_the_weights_are_the_average_of_the_member_fine_tunes(tmp_path):
    import torch
    from safetensors.torch import load_file

    def weights(seeds):
        out = tmp_path / f"m{'-'.join(map(str, seeds))}.safetensors"
        student.train(out=out, teacher_labels=None, epochs=1, max_examples=32, member_seeds=seeds)
        return {k: v.float() for k, v in load_file(str(out)).items()}

    first, second, soup = weights((0,)), weights((1,)), weights((0, 1))
    assert set(soup) == set(first) and any(k.startswith("layer.") for k in soup)
    assert any((first[k] - second[k]).abs().max() > 1e-3 for k in soup)  # members differ
    for key in soup:  # float16 files: equal to rounding
        assert torch.allclose(soup[key], (first[key] + second[key]) / 2, rtol=2e-3, atol=2e-3)


def test_training_is_deterministic_and_writes_weights_and_metadata(tmp_path):
    out = tmp_path / "student.safetensors"
    meta = student.train(out=out, teacher_labels=None, epochs=1, max_examples=48)
    first = out.read_bytes()
    student.train(out=out, teacher_labels=None, epochs=1, max_examples=48)
    assert out.read_bytes() == first
    assert json.loads(out.with_suffix(".json").read_text()) == meta
    assert set(meta["accuracy"]) >= {"dataset", "heldout", "task_feedback"}
    model = StudentModel(weights_path=out)
    assert -1.0 <= model.score("good job") <= 1.0


def test_a_shallower_student_keeps_only_the_layers_it_was_trained_on(tmp_path, monkeypatch):
    monkeypatch.setattr(student, "ENCODER_LAYERS", 2)
    monkeypatch.setattr(student, "TRAINED_LAYERS", 1)
    out = tmp_path / "shallow.safetensors"
    meta = student.train(out=out, teacher_labels=None, epochs=1, max_examples=32)
    assert "first 2 of 6 layers" in meta["architecture"]
    from safetensors.torch import load_file

    assert {k.split(".")[1] for k in load_file(str(out)) if k.startswith("layer.")} == {"1"}
    model = StudentModel(weights_path=out)
    assert len(model.encoder.model.encoder.layer) == 2 == len(model.encoder._lean.layers)
    assert -1.0 <= model.score("good job") <= 1.0


def test_train_command_shows_development_figures_not_evaluation_ones(monkeypatch, tmp_path):
    # A candidate is judged on the development lists; its evaluation figures stay in the
    # metadata so that whoever trains it does not see them before deciding.
    from click.testing import CliRunner

    from voicereward.cli import main

    meta = {
        "training_set": {"utterances": 12},
        "accuracy": {"dataset": 0.123, "heldout": 0.456, "task_feedback": 0.789},
        "development_accuracy": {"dev": 0.901, "dev5": 0.902},
    }
    monkeypatch.setattr(student, "train", lambda **kwargs: meta)
    out = tmp_path / "student.safetensors"
    result = CliRunner().invoke(main, ["sentiment", "train", "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert "dev 0.901" in result.output and "dev5 0.902" in result.output
    assert not any(f"{v:.3f}" in result.output for v in meta["accuracy"].values())
