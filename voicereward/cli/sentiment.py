"""``voicereward sentiment``: train, rebuild and use the text sentiment models
(voicereward.language: ``train``, ``llm-prompts``, ``score``)."""

from __future__ import annotations

import click

from voicereward.cli import options as opt
from voicereward.language import llm_prompts  # light: the prompt file, no model
from voicereward.language.training import prompts as llm_prompt_training  # light: defaults


@click.group()
def sentiment() -> None:
    """Train and use the text sentiment model (score in [-1, 1], positive -> +1)."""


@sentiment.command("train")
@opt.choice_option(
    "--model",
    "which",
    choices=("student", "minilm"),
    default="student",
    help="student: the default model (MiniLM's top layers fine-tuned on generated feedback, "
    "with the committed teacher labels); minilm: the earlier frozen-encoder head.",
)
@opt.file_option(
    "--out",
    output=True,
    help="Where to write the weights (.safetensors; metadata beside it as .json). Default: the "
    "package's voicereward/data/sentiment_student.safetensors (or sentiment_head.safetensors).",
)
@opt.seed_option(
    "Seed of the generated training set (minilm: also of the fit; the student's three "
    "fine-tunes have their own fixed seeds, whose weights are averaged)."
)
@opt.list_option(
    "--signals",
    help="minilm only: comma-separated or repeated training signals out of lexicon, "
    "multiword, frames, negation, exhortation, neutral (default: lexicon, frames, negation, "
    "neutral).",
)
@click.option(
    "--label-with-teacher",
    is_flag=True,
    help="student only: first label the generated texts missing from "
    "corpora/student_teacher_labels.csv with the 'llm' backend (needs the llm extra; slow).",
)
@opt.friendly_errors
def sentiment_train_command(
    which: str, out: str | None, seed: int, signals: list[str] | None, label_with_teacher: bool
) -> None:
    """Train a sentiment model deterministically (minutes on 2 cores)."""
    if which == "minilm":
        from voicereward.language.base import HEAD_PATH
        from voicereward.language.training import head as sentiment_train

        chosen = tuple(signals) if signals else sentiment_train.DEFAULT_SIGNALS
        meta = sentiment_train.train(out=out, seed=seed, signals=chosen, progress=click.echo)
        click.echo(
            f"wrote {out or HEAD_PATH} (+ .json): {meta['examples']} examples, dataset accuracy "
            f"{meta['accuracy']['dataset']:.3f}, held-out {meta['accuracy']['heldout']:.3f}"
        )
        return
    from voicereward.language.base import STUDENT_PATH
    from voicereward.language.training import student as sentiment_student

    if label_with_teacher:
        examples, _ = sentiment_student.training_examples(seed)
        from voicereward.language.llm import teacher

        sentiment_student.label_with_teacher(
            [e.text for e in examples], teacher(), progress=click.echo
        )
    meta = sentiment_student.train(out=out, seed=seed, progress=click.echo)
    # Only the development lists' figures: whoever trains a candidate decides on those, and
    # should not see the evaluation lists' before deciding (they are in the .json's "accuracy").
    development = ", ".join(f"{k} {v:.3f}" for k, v in meta["development_accuracy"].items())
    click.echo(
        f"wrote {out or STUDENT_PATH} (+ .json): {meta['training_set']['utterances']} texts; "
        f"development lists: {development} (evaluation lists: 'accuracy' in the .json, or "
        "eval/sentiment_bench.py)"
    )


@sentiment.command("llm-prompts")
@opt.file_option(
    "--out",
    output=True,
    help="Where to write the prompt file. Default: the package's "
    "voicereward/data/llm_prompts.json.",
)
@opt.seed_option(
    "Seed of the first prompt's draw (the next prompts' and the fit sample's follow it).",
    default=llm_prompt_training.PROMPT_SEED,
)
@click.option(
    "--sets",
    type=click.IntRange(1, 8),
    default=llm_prompt_training.PROMPT_SETS,
    show_default=True,
    help="Prompts, averaged.",
)
@click.option(
    "--retrieved",
    type=click.IntRange(0, 16),
    default=llm_prompt_training.RETRIEVED_EXAMPLES,
    show_default=True,
    help="Generated examples nearest each text to read with it (0: none, as in the committed "
    "file). Read such a file with load_sentiment('llm', prompt_file=FILE).",
)
@opt.friendly_errors
def sentiment_llm_prompts_command(out: str | None, seed: int, sets: int, retrieved: int) -> None:
    """Rebuild the llm backend's many-shot prompts and label offsets (Gemma 3 270M; needs the
    llm extra; minutes on 2 cores). The defaults rebuild the committed file."""
    record = llm_prompt_training.build(
        out=out or llm_prompts.PROMPT_FILE,
        sets=sets,
        retrieved=retrieved,
        seed=seed,
        progress=click.echo,
    )
    development = ", ".join(f"{k} {v:.3f}" for k, v in record["development_accuracy"].items())
    click.echo(
        f"wrote {out or llm_prompts.PROMPT_FILE}: {len(record['prompts'])} prompts of "
        f"{len(record['prompts'][0]['examples'])} examples; development lists: {development}"
    )


@sentiment.command("score")
@click.argument("texts", nargs=-1, required=True)
@click.option(
    "--model",
    default=None,
    help="Sentiment model: student (default), minilm (the earlier head), llm (Gemma 3 270M read "
    "few-shot, needs the llm extra; llm:smollm2-135m for SmolLM2), vader, or a Hugging Face "
    "sequence-classification checkpoint path or hub id.",
)
@opt.json_option("One JSON object per line.")
@opt.friendly_errors
def sentiment_score_command(texts: tuple[str, ...], model: str | None, as_json: bool) -> None:
    """Score each TEXT in [-1, 1] (one batched pass)."""
    from voicereward.language import load_sentiment

    scorer = load_sentiment(model)
    for text, score in zip(texts, scorer.score_batch(list(texts)), strict=True):
        if as_json:
            opt.echo_json({"text": text, "score": score, "model": scorer.name})
        else:
            click.echo(f"{score:+.3f}\t{text}")
