"""``voicereward dataset``: build and show the 100-phrase feedback dataset (voicereward.corpora)."""

from __future__ import annotations

import click

from voicereward.cli import options as opt


@click.group()
def dataset() -> None:
    """Build and inspect the 100-phrase feedback dataset."""


@dataset.command("build")
@opt.file_option(
    "--out",
    output=True,
    help="Where to write the CSV (default: the package's corpora/feedback_phrases.csv).",
)
@click.option(
    "--huliu",
    type=click.Path(),
    default=None,
    help="Folder with the original Hu & Liu positive-words.txt / negative-words.txt "
    "(default: $VOICEREWARD_HULIU, then the copy `make huliu` puts in the environment).",
)
@click.option(
    "--afinn", type=click.Path(), default=None, help="AFINN file (default: AFINN-en-165)."
)
@opt.friendly_errors
def dataset_build(out: str | None, huliu: str | None, afinn: str | None) -> None:
    """Rebuild the dataset from the lexicons and the classroom list, deterministically."""
    from collections import Counter

    from voicereward import corpora
    from voicereward.files import write_atomic

    phrases = corpora.build_dataset(huliu_path=huliu, afinn_path=afinn)
    path = write_atomic(out or corpora.DATASET_PATH, corpora.dataset_to_csv(phrases))
    counts = Counter((p.source, p.label) for p in phrases)
    summary = ", ".join(f"{src} {lab:+d}: {n}" for (src, lab), n in sorted(counts.items()))
    click.echo(f"wrote {len(phrases)} phrases to {path} ({summary})")


@dataset.command("show")
@opt.json_option("Print a JSON list of rows instead.")
@opt.file_option(
    "--path", help="Dataset CSV to show (default: the committed corpora/feedback_phrases.csv)."
)
@opt.friendly_errors
def dataset_show(as_json: bool, path: str | None) -> None:
    """Show the dataset as a table with counts per source and label."""
    from collections import Counter
    from dataclasses import asdict

    from voicereward import corpora

    phrases = corpora.load_dataset(path)
    if as_json:
        opt.echo_json([asdict(p) for p in phrases], indent=1)
        return
    click.echo(f"{'id':<7} {'label':>5}  {'source':<9} {'score':>5}  {'rule':<20} text")
    for p in phrases:
        score = "" if p.source_score is None else p.source_score
        click.echo(f"{p.id:<7} {p.label:>+5}  {p.source:<9} {score:>5}  {p.rule:<20} {p.text}")
    counts = Counter((p.source, p.label) for p in phrases)
    click.echo("")
    click.echo(f"{'source':<10} {'+1':>4} {'-1':>4}")
    for source in sorted({p.source for p in phrases}):
        click.echo(f"{source:<10} {counts[source, 1]:>4} {counts[source, -1]:>4}")
    click.echo(
        f"{'total':<10} {sum(p.label > 0 for p in phrases):>4} "
        f"{sum(p.label < 0 for p in phrases):>4}"
    )
