"""Write ``corpora/natural/utterances.csv`` from its hand-written source, and check the corpus.

The source, ``utterances.txt``, holds one utterance a line under ``## KIND SIGN`` headers
(SIGN ``+1``, ``-1`` or ``0``; ``#`` starts a comment). The builder keeps, in source order,
every line that is new after :func:`voicereward.text.normalize` (case, punctuation,
contractions and fillers ignored) and is not one of the 100 dataset phrases
(``corpora/feedback_phrases.csv``, normalised the same way). A line that is nothing but
fillers ("Um.", "Hmm.") normalises to nothing; it keeps its own lower-cased text as its key,
so those stray words are neither duplicates of one another nor dropped. ``words`` counts the
spoken words (:func:`voicereward.corpora.count_words`).

The split files (``fit.csv``, ``validation.csv``, ``evaluation.csv``) are frozen data: the
script that drew them was lost, and the evaluation split must never be redrawn, so this
builder does not write them. ``--check`` verifies them instead: together they hold every row
of ``utterances.csv`` exactly once (same sign, kind and words), and their counts are those of
the README's table.

Examples::

    python eval/build_natural_corpus.py           # rewrite utterances.csv from the source
    python eval/build_natural_corpus.py --check   # exit 1 if a file would change or a check fails
"""

from __future__ import annotations

import argparse
import csv
import io
import re
import sys
from collections import Counter
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from voicereward import corpora  # noqa: E402
from voicereward.corpora import LENGTH_BUCKETS, NATURAL_SPLITS, NaturalUtterance  # noqa: E402
from voicereward.text import normalize  # noqa: E402

FOLDER = REPO / "corpora" / "natural"
SIGNS = {"+1": 1, "1": 1, "-1": -1, "0": 0}
HEADER = re.compile(r"##\s+(\w+)\s+(\S+)\s*$")
TABLE_ROW = re.compile(
    r"\|\s*(\w+)\s*\|\s*(\d+)\s*\|\s*(\d+) / (\d+) / (\d+)\s*\|\s*(\d+) / (\d+) / (\d+)\s*\|"
)


class SourceError(ValueError):
    """``utterances.txt`` cannot be parsed; the message names the line."""


def parse_source(text: str) -> list[NaturalUtterance]:
    """Every utterance line of ``utterances.txt`` with its section's kind and sign."""
    found: list[NaturalUtterance] = []
    kind, sign = None, None
    for number, raw in enumerate(text.splitlines(), 1):
        line = raw.strip()
        if line.startswith("##"):
            match = HEADER.fullmatch(line)
            if match is None or match.group(2) not in SIGNS:
                raise SourceError(f"line {number}: a header is '## KIND SIGN' (SIGN +1, -1 or 0)")
            kind, sign = match.group(1), SIGNS[match.group(2)]
        elif line and not line.startswith("#"):
            if kind is None or sign is None:
                raise SourceError(f"line {number}: an utterance before any '## KIND SIGN' header")
            found.append(NaturalUtterance(line, sign, kind, corpora.count_words(line)))
    return found


def text_key(text: str) -> str:
    """What a text says (:func:`normalize`); a text of fillers only keeps its own words."""
    return normalize(text) or " ".join(re.sub(r"[^\w' ]+", " ", text.lower()).split())


def build_utterances(
    source: list[NaturalUtterance], dataset_texts: list[str]
) -> tuple[list[NaturalUtterance], list[str], list[str]]:
    """``(kept, duplicates, dataset phrases)``: the source lines kept, in order, and the texts
    left out as repeats of an earlier line or as one of the dataset's phrases."""
    dataset = {normalize(text) for text in dataset_texts}
    seen: set[str] = set()
    kept, duplicates, in_dataset = [], [], []
    for utterance in source:
        key = text_key(utterance.text)
        if key in dataset:
            in_dataset.append(utterance.text)
        elif key in seen:
            duplicates.append(utterance.text)
        else:
            kept.append(utterance)
        seen.add(key)
    return kept, duplicates, in_dataset


def corpus_csv(utterances: list[NaturalUtterance]) -> str:
    """The utterances as the committed CSV's text (``text,sign,kind,words``, ``\\n`` lines)."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(corpora.NATURAL_FIELDS)
    for u in utterances:
        writer.writerow((u.text, u.sign, u.kind, u.words))
    return buffer.getvalue()


def split_problems(
    utterances: list[NaturalUtterance], splits: dict[str, list[NaturalUtterance]]
) -> list[str]:
    """Why the splits are not a partition of ``utterances`` (empty when they are)."""
    where: dict[NaturalUtterance, list[str]] = {}
    for name, rows in splits.items():
        for row in rows:
            where.setdefault(row, []).append(name)
    problems = [
        f"{u.text!r} is in {' and '.join(where[u])}"
        for u in utterances
        if len(where.get(u, [])) > 1
    ]
    problems += [f"{u.text!r} is in no split" for u in utterances if u not in where]
    corpus = set(utterances)
    problems += [
        f"{row.text!r} ({', '.join(names)}) is not a row of utterances.csv"
        for row, names in where.items()
        if row not in corpus
    ]
    return problems


Counts = tuple[int, tuple[int, int, int], tuple[int, int, int]]
"""(utterances, (+1, -1, 0), (1-3, 4-9, 10+ words))."""


def split_counts(rows: list[NaturalUtterance]) -> Counts:
    """The README table's counts of one split."""
    signs = Counter(u.sign for u in rows)
    buckets = Counter(corpora.length_bucket(u.words) for u in rows)
    return (
        len(rows),
        (signs[1], signs[-1], signs[0]),
        tuple(buckets[b] for b in LENGTH_BUCKETS),  # type: ignore[return-value]
    )


def readme_counts(readme: str) -> dict[str, Counts]:
    """The counts table of the corpus's README, ``{split: counts}``."""
    table = {}
    for match in TABLE_ROW.finditer(readme):
        values = [int(v) for v in match.groups()[1:]]
        if match.group(1) in NATURAL_SPLITS:
            table[match.group(1)] = (values[0], tuple(values[1:4]), tuple(values[4:7]))
    return table  # type: ignore[return-value]


def check(folder: Path, built: str) -> list[str]:
    """Every reason the corpus in ``folder`` is not what it should be (empty: all is well)."""
    problems = []
    target = folder / "utterances.csv"
    if not target.is_file() or target.read_text(encoding="utf-8") != built:
        problems.append(f"{target} would change (run eval/build_natural_corpus.py)")
    utterances = corpora.read_natural_csv(target) if target.is_file() else []
    splits = {name: corpora.read_natural_csv(folder / f"{name}.csv") for name in NATURAL_SPLITS}
    problems += split_problems(utterances, splits)
    documented = readme_counts((folder / "README.md").read_text(encoding="utf-8"))
    for name, rows in splits.items():
        counted = split_counts(rows)
        if documented.get(name) != counted:
            problems.append(
                f"README.md's counts for {name} are {documented.get(name)}, the file has {counted}"
            )
    return problems


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="write nothing; exit 1 on a change")
    parser.add_argument("--folder", type=Path, default=FOLDER, help="the corpus folder")
    args = parser.parse_args(argv)
    try:
        source = parse_source((args.folder / "utterances.txt").read_text(encoding="utf-8"))
    except SourceError as exc:
        print(f"error: {args.folder / 'utterances.txt'}: {exc}", file=sys.stderr)
        return 2
    kept, duplicates, in_dataset = build_utterances(
        source, [p.text for p in corpora.load_dataset()]
    )
    print(
        f"{len(source)} source lines: {len(kept)} kept, {len(duplicates)} repeats "
        f"({', '.join(duplicates) or 'none'}), {len(in_dataset)} dataset phrases left out"
    )
    built = corpus_csv(kept)
    if not args.check:
        (args.folder / "utterances.csv").write_text(built, encoding="utf-8")
        print(f"wrote {args.folder / 'utterances.csv'} (the split files are frozen: not written)")
        return 0
    try:
        problems = check(args.folder, built)
    except (corpora.LexiconError, OSError) as exc:
        problems = [str(exc)]
    for problem in problems[:20]:
        print(f"check failed: {problem}", file=sys.stderr)
    if problems[20:]:
        print(f"... and {len(problems) - 20} more", file=sys.stderr)
    if not problems:
        print("utterances.csv is up to date; the splits partition it; README's counts match")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
