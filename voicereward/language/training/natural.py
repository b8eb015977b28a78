"""Training material beyond the generator: natural feedback and text that carries no verdict.

Why (issue 28): on natural trainer speech the generator-trained student missed requests to
keep or repeat an action, mixed verdicts, long sentences and praise by negation, and gave a
confident sign to text that judges nothing or was misheard ("table", "and then", a garbled
clip). This module adds, to the generated utterances of
:mod:`voicereward.language.training.utterances`:

- ``natural_*`` kinds: the natural corpus's **fit** split (``corpora/natural/fit.csv``; sign
  +1 / -1 as positive / negative, 0 as neutral). Validation texts are only measured; the
  evaluation split is never read here.
- ``stray``: fillers, discourse markers and closed-class words alone or in short runs
  ("so", "and then the", "let me think");
- ``garbled``: training texts whose verdict-carrying words (and some others) were replaced by
  random words of the generator's own no-verdict texts, as a misheard clip reads
  ("that was really the hallway");
- ``truncated``: leading fragments of training texts that hold no verdict word ("that was",
  "you put the");
- ``asr_*`` (only when a confusions file is given): the ASR's transcripts of **fit**-split
  clips that differ from their reference, with the reference's sign when the transcript keeps
  every verdict word of the reference, neutral when it keeps none (the rest is ambiguous and
  left out).

A word "carries a verdict" when it is in AFINN or Hu & Liu's lexicon, in the generator's
evaluative word lists, or in :data:`VERDICT_CUES` (negations, directions, "again", "yes"):
garbled and truncated texts are neutral only if none of their words does. Every new text
passes the student's exclusion rule (evaluation and development lists) and must not be, or
contain when multi-word, a natural validation text.
"""

from __future__ import annotations

import csv
import random
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from voicereward import corpora
from voicereward.files import file_sha256
from voicereward.language.training import utterance_grammar as grammar
from voicereward.language.training.utterances import Utterance
from voicereward.text import normalize

NATURAL_DIR = corpora.CORPORA_DIR / "natural"
FIT_PATH = NATURAL_DIR / "fit.csv"
VALIDATION_PATH = NATURAL_DIR / "validation.csv"
# Whisper transcripts of the fit/validation audio (written by the ASR study, not committed
# with the corpus); only its fit rows are training material.
ASR_CONFUSIONS_NAME = "asr_confusions_fit.csv"

# Words that judge or correct without being in a sentiment lexicon: a text holding one is
# never made a "no verdict" example.
VERDICT_CUES = frozenset(
    """no not never nope nah nothing none neither nor without yes yeah yep yup exactly correct
    again stop wait careful whoa oops more less too enough much higher lower faster slower
    further closer left right up down back forward forwards backwards level straight even flat
    off on keep repeat same like that's just only still almost nearly barely hardly quite very
    really so better worse best worst than thanks thank please sorry okay ok alright fine well
    done got nailed it's""".split()
)
# Closed-class words and discourse markers: the stray words of a misheard or cut-off clip.
STRAY_WORDS = tuple(
    """the a an and then so but or of to in at with for from this these those it there here
    what where who which when how anyway now table door cup robot chair kitchen hallway phone
    camera box tray window corner floor sofa wall""".split()
)
STRAY_PHRASES = tuple(
    w.replace("-", " ")
    for w in """okay-so and-then so-then and-so but-then let-me-see let-me-think one-second
    hang-on hold-on where-was-i you-know i-mean what-was-that the-table the-door the-cup
    the-robot and-the so-the then-the to-the of-the in-the it-is-the there-is-the
    what-about-the and-then-the""".split()
)

# The words a truncated (cut-off) text may hold: articles, pronouns, auxiliaries, prepositions.
TRUNCATION_WORDS = frozenset(
    """the a an and then so but or of to in at with for from this these those it there here
    what where who which when how now you i we he she they your my our its that was is are
    were be been will would could can should have has had am""".split()
)
STRAY_RUNS = 120  # random 2-4 word runs of stray words
GARBLED = 600  # real-word substitutions of training texts
TRUNCATED = 300  # verdict-free leading fragments of training texts
REPLACE_SHARE = 0.3  # chance that a word without a verdict is replaced too


@dataclass
class Material:
    """The added utterances and where they came from (for the model's metadata)."""

    utterances: list[Utterance]
    stats: dict[str, Any] = field(default_factory=dict)


def read_natural(path: str | Path) -> list[tuple[str, int, str]]:
    """``(text, sign, kind)`` rows of a natural corpus CSV (``text,sign,kind,words``)."""
    file = Path(path)
    if file.name == "evaluation.csv":
        raise ValueError(f"{file}: the evaluation split is frozen; train on fit.csv only")
    with file.open(newline="", encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    out = []
    for number, row in enumerate(rows, 2):
        if row.get("sign") not in ("-1", "0", "1") or not (row.get("text") or "").strip():
            raise ValueError(f"{file}, line {number}: need a text and a sign -1, 0 or 1")
        out.append((row["text"], int(row["sign"]), row.get("kind") or "natural"))
    return out


def verdict_words() -> frozenset[str]:
    """Every word that may carry a verdict: lexicons, the generator's evaluative words, cues."""
    words = set(corpora.load_afinn()) | set(corpora.load_huliu()) | VERDICT_CUES
    for table in (grammar.POSITIVE_WORDS, grammar.NEGATIVE_WORDS, grammar.NEGATABLE_NEGATIVE):
        for phrase in table:
            words.update(normalize(phrase).split())
    return frozenset(normalize(w) for w in words if normalize(w))


def neutral_vocabulary(generated: Sequence[Utterance], verdict: frozenset[str]) -> list[str]:
    """Words of the generator's neutral texts that carry no verdict (the substitution pool)."""
    words = {w for u in generated if u.label == 0 for w in u.text.split()}
    return sorted(words - verdict)


def _stray(rng: random.Random) -> list[str]:
    singles = [normalize(w) for w in STRAY_WORDS]
    texts = singles + [normalize(p) for p in STRAY_PHRASES]
    for _ in range(STRAY_RUNS):
        texts.append(" ".join(rng.choice(singles) for _ in range(rng.randint(2, 4))))
    return texts


def _garbled(sources: Sequence[Utterance], pool: Sequence[str], rng: random.Random) -> list[str]:
    """Verdict texts with every word outside the pool (and some inside) replaced by pool
    words: what is left is the text's rhythm with no word that could carry its verdict."""
    known = set(pool)
    verdicts = [u for u in sources if u.label != 0]
    out = []
    for source in rng.sample(verdicts, min(GARBLED, len(verdicts))):
        words = source.text.split()
        garbled = [
            rng.choice(pool) if w not in known or rng.random() < REPLACE_SHARE else w for w in words
        ]
        if garbled != words:
            out.append(" ".join(garbled))
    return out


def _truncated(sources: Sequence[Utterance], verdict: frozenset[str], rng: random.Random) -> list:
    """Leading fragments (1 to n-1 words) of verdict texts made of closed-class words only
    ("that was", "you are the"): a cut-off clip before its verdict. Content words are never
    kept ("do that" may be a request to repeat, "you hesitated" a criticism)."""
    fragments = []
    for source in sources:
        if source.label == 0:
            continue
        words = source.text.split()
        for end in range(1, len(words)):
            if any(w in verdict or w not in TRUNCATION_WORDS for w in words[:end]):
                break
            fragments.append(" ".join(words[:end]))
    unique = sorted(set(fragments))
    return rng.sample(unique, min(TRUNCATED, len(unique)))


def asr_confusions(path: str | Path, verdict: frozenset[str]) -> tuple[list[Utterance], dict]:
    """Training utterances from an ASR confusions file's fit rows (see the module doc)."""
    file = Path(path)
    out, skipped = confusion_utterances(file, FIT_PATH, verdict)
    rows = len(out) + sum(skipped.values())  # every row is used or counted as skipped
    stats = {"file": file.name, "sha256": file_sha256(file), "rows": rows, **skipped}
    return out, stats


def confusion_utterances(
    path: str | Path, split_path: str | Path, verdict: frozenset[str]
) -> tuple[list[Utterance], Counter]:
    """The rows of a confusions file (``text, transcript, sign, ...``) whose reference is a
    text of the split ``split_path`` and whose transcript differs from it, as utterances of
    kind ``asr_verdict`` (the reference's sign: the transcript keeps every verdict word of the
    reference) or ``asr_garbled`` (0: it keeps none, or the reference has no verdict); the rest
    is counted as ``ambiguous``. The fit rows are training material; the validation rows are
    the development list of the ASR's own confusions (``eval/natural_sentiment.py``)."""
    with Path(path).open(newline="", encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    split = {normalize(t) for t, _, _ in read_natural(split_path)}
    out: list[Utterance] = []
    skipped: Counter = Counter()
    for row in rows:
        reference, transcript = normalize(row["text"]), normalize(row["transcript"])
        if reference not in split:  # another split's rows are never used here
            skipped["not_in_split"] += 1
            continue
        if not transcript or transcript == reference:
            skipped["same_or_empty"] += 1
            continue
        sign = int(row["sign"])
        needed = {w for w in reference.split() if w in verdict}
        kept = needed & set(transcript.split())
        if sign == 0 or not kept and not set(transcript.split()) & verdict:
            out.append(Utterance(transcript, 0, "asr_garbled"))
        elif needed and kept == needed:
            out.append(Utterance(transcript, sign, "asr_verdict"))
        else:
            skipped["ambiguous"] += 1
    return out, skipped


def material(
    generated: Sequence[Utterance],
    excludes: Callable[[str], bool],
    seed: int = 0,
    asr_confusions_path: str | Path | None = None,
) -> Material:
    """The natural fit texts and the generated no-verdict texts, deduplicated against
    ``generated`` and each other (the first label kept; a natural text whose label
    disagrees with the generator's is listed in the stats), none excluded by ``excludes``
    or equal to (or containing, when multi-word) a natural validation text.

    Args:
        generated: the generator's utterances (their neutral texts feed the substitution pool).
        excludes: the student's exclusion rule (evaluation and development lists).
        seed: seeds the sampling and substitutions.
        asr_confusions_path: an ASR confusions file (its fit rows are used); None: none.
    """
    rng = random.Random(seed)
    verdict = verdict_words()
    validation = {normalize(t) for t, _, _ in read_natural(VALIDATION_PATH)}
    inside = [v for v in validation if " " in v]

    def touches_validation(text: str) -> bool:
        padded = f" {text} "
        return text in validation or any(f" {v} " in padded for v in inside)

    natural = [Utterance(normalize(t), s, f"natural_{k}") for t, s, k in read_natural(FIT_PATH)]
    pool = neutral_vocabulary(generated, verdict)
    sources = [*generated, *natural]
    candidates = natural + [
        *(Utterance(t, 0, "stray") for t in _stray(rng)),
        *(Utterance(t, 0, "garbled") for t in _garbled(sources, pool, rng)),
        *(Utterance(t, 0, "truncated") for t in _truncated(sources, verdict, rng)),
    ]
    asr_stats = None
    if asr_confusions_path is not None:
        confused, asr_stats = asr_confusions(asr_confusions_path, verdict)
        candidates += confused
    labels = {u.text: u.label for u in generated}
    kept: list[Utterance] = []
    conflicts: dict[str, int] = {}
    dropped = Counter()
    for utterance in candidates:
        text = utterance.text
        if not text:
            dropped["empty"] += 1  # a filler alone normalises to nothing: it scores 0 anyway
        elif excludes(text):
            dropped["excluded_as_evaluation"] += 1
        elif touches_validation(text):
            dropped["validation_text"] += 1
        elif text in labels:
            # A natural text the generator also makes (the corpus sent those to fit) is kept
            # once, with the generator's label; a disagreement is listed. The one there is,
            # "do that again" (corpus: keep_repeat, praise; generator: retry), stays
            # criticism: relabelled as praise it turned the dataset's "Do it again" (-1)
            # positive (validation variant 1, dataset 97%).
            dropped["duplicate"] += 1
            if labels[text] != utterance.label:
                conflicts[text] = utterance.label
        else:
            labels[text] = utterance.label
            kept.append(utterance)
    stats = {
        "natural_fit": {"file": f"natural/{FIT_PATH.name}", "sha256": file_sha256(FIT_PATH)},
        "validation_excluded": {
            "file": f"natural/{VALIDATION_PATH.name}",
            "sha256": file_sha256(VALIDATION_PATH),
        },
        "added": dict(sorted(Counter(u.kind for u in kept).items())),
        "dropped": dict(sorted(dropped.items())),
        "substitution_pool_words": len(pool),
        "asr_confusions": asr_stats,
        "no_verdict_rule": "no word in AFINN, Hu-Liu, the generator's evaluative lists or "
        "VERDICT_CUES (voicereward.language.training.natural)",
    }
    stats["label_conflicts_kept_generated"] = dict(sorted(conflicts.items()))
    return Material(kept, stats)


NO_VERDICT_MAX = 0.5  # the corpus README's rule 4: no-verdict texts must score |s| below this


def validation_figures(model: Any, path: str | Path = VALIDATION_PATH) -> dict[str, Any]:
    """Rule 4's figures on the natural validation texts: sign accuracy over the verdict texts
    (overall and ``{kind: [right, n]}``), wrong signs apart from right ones, and the share of
    no-verdict texts with ``|score| <`` :data:`NO_VERDICT_MAX`."""
    rows = read_natural(path)
    scores = model.score_batch([text for text, _, _ in rows])
    by_kind: dict[str, list[int]] = {}
    quiet = no_verdict = 0
    for (_, sign, kind), score in zip(rows, scores, strict=True):
        if sign == 0:
            no_verdict += 1
            quiet += abs(score) < NO_VERDICT_MAX
            continue
        tally = by_kind.setdefault(kind, [0, 0])
        tally[0] += score != 0 and (score > 0) == (sign > 0)
        tally[1] += 1
    right = sum(r for r, _ in by_kind.values())
    total = sum(n for _, n in by_kind.values())
    return {
        "file": f"natural/{Path(path).name}",
        "sign_accuracy": right / total if total else float("nan"),
        "verdict_texts": total,
        "by_kind": dict(sorted(by_kind.items())),
        "no_verdict_quiet": quiet / no_verdict if no_verdict else float("nan"),
        "no_verdict_texts": no_verdict,
        "rule": f"sign for +-1; |score| < {NO_VERDICT_MAX} for 0",
    }
