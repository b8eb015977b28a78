"""A generator of spoken task feedback, each utterance with the label its construction implies.

The default sentiment model (:mod:`voicereward.language.student`) is trained on these texts.
They are built from small hand-written grammars, one per kind of feedback a person gives a
robot that carries a table with them:

- ``praise`` / ``criticism``: an evaluative word alone or in a frame ("that was {adj}", "what a
  {adj} {noun}", "{adj} {noun}, robot"), with intensifiers ("really", "so");
- ``negated``: the same words negated ("that was not {adj}", "not a {adj} {noun}"): negated
  praise is criticism, negated criticism ("not bad") is praise;
- ``correction``: directions and amounts that say the action was wrong ("a bit higher",
  "the other way", "too far", "lower your end");
- ``retry``: asking for a repeat ("give it another go");
- ``idiom``: fixed expressions ("bang on", "you blew it");
- ``hedge``: softened judgements ("i think that is fine", "kind of sloppy");
- ``exclamation``: interjections ("hooray", "oh no");
- ``action``: what the robot did, judged through verbs and nouns rather than adjectives ("you
  pulled it off", "you spilled it"), and their negations ("you did not drop it", "no wobbles
  at all" are praise; "you didn't get it right" is criticism), and comparatives ("that could be
  better" is criticism);
- ``neutral``: instructions and remarks that judge nothing ("we walk to the door").

Each template may take ASR-style variants (:func:`surface_variants`): capitalisation,
punctuation, a leading filler, repetition. Texts are normalised (:func:`voicereward.text.normalize`)
and deduplicated, so a variant that normalises to an earlier text is counted, not kept twice.

Nothing here is copied from an evaluation list;
:class:`voicereward.language.training.head.Exclusions`
drops any generated text that equals an evaluation phrase or contains a multi-word one.

The word lists and frames are in :mod:`voicereward.language.training.utterance_grammar`;
this module decides which frames take which words, with which label, in which order.
"""

from __future__ import annotations

import itertools
import random
from collections import Counter
from collections.abc import Iterable, Iterator
from dataclasses import dataclass

from voicereward.language.training import utterance_grammar as grammar
from voicereward.text import normalize


def __getattr__(name: str):
    """The grammar tables lived in this module before they moved to
    :mod:`~.utterance_grammar`: ``from ...utterances import POSITIVE_WORDS`` keeps working."""
    if name.isupper() and hasattr(grammar, name):
        return getattr(grammar, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


@dataclass(frozen=True)
class Utterance:
    """One generated text, its label (-1, 0, +1) and the kind of feedback it is."""

    text: str
    label: int
    kind: str


def _frames(frames, words, label, kind, rng: random.Random) -> Iterator[Utterance]:
    for frame in frames:
        for word in words:
            text = frame.format(
                adj=word,
                noun=rng.choice(grammar.NOUNS),
                int=rng.choice(grammar.INTENSIFIERS),
                subj=rng.choice(grammar.SUBJECTS),
            )
            yield Utterance(text, label, kind)


def _slots(pattern: str, slots: dict[str, tuple[str, ...]]) -> Iterator[str]:
    names = [name for name in slots if "{" + name + "}" in pattern]
    for values in itertools.product(*(slots[name] for name in names)):
        yield pattern.format(**dict(zip(names, values, strict=True)))


def _sampled(patterns, slots, n: int, label: int, kind: str, rng: random.Random) -> list[Utterance]:
    """Each pattern filled with every slot combination, then ``n`` of them sampled (all if
    fewer), so a pattern with many slots does not outweigh the rest."""
    out = []
    for pattern in patterns:
        filled = sorted(set(_slots(pattern, slots)))
        out += [Utterance(t, label, kind) for t in rng.sample(filled, min(n, len(filled)))]
    return out


def _fixed(texts: Iterable[str], label: int, kind: str) -> list[Utterance]:
    """Texts taken as they are, all with one label and kind."""
    return [Utterance(t, label, kind) for t in texts]


def base_utterances(seed: int = 0) -> list[Utterance]:
    """Every template filled (slot combinations of a template are capped by sampling)."""
    rng = random.Random(seed)
    out: list[Utterance] = []
    out += _frames(grammar.PRAISE_FRAMES, grammar.POSITIVE_WORDS, 1, "praise", rng)
    out += _frames(grammar.PRAISE_FRAMES, grammar.NEGATIVE_WORDS, -1, "criticism", rng)
    out += _frames(grammar.NEGATED_FRAMES, grammar.POSITIVE_WORDS, -1, "negated", rng)
    out += _frames(grammar.NEGATED_FRAMES, grammar.NEGATABLE_NEGATIVE, 1, "negated", rng)
    out += _fixed(grammar.POSITIVE_IDIOMS, 1, "idiom")
    out += _fixed(grammar.NEGATIVE_IDIOMS, -1, "idiom")
    out += _sampled(grammar.CORRECTIONS, grammar.CORRECTION_SLOTS, 12, -1, "correction", rng)
    out += _fixed(grammar.FIXED_CORRECTIONS, -1, "correction")
    out += _fixed(grammar.RETRIES, -1, "retry")
    out += _frames(grammar.HEDGES_POSITIVE, grammar.POSITIVE_WORDS[:16], 1, "hedge", rng)
    out += _frames(grammar.HEDGES_POSITIVE, grammar.NEGATIVE_WORDS[:12], -1, "hedge", rng)
    out += _fixed(grammar.EXCLAMATIONS_POSITIVE, 1, "exclamation")
    out += _fixed(grammar.EXCLAMATIONS_NEGATIVE, -1, "exclamation")
    out += _sampled(grammar.ACTION_FRAMES_POSITIVE, grammar.ACTION_SLOTS, 10, 1, "action", rng)
    out += _sampled(grammar.ACTION_FRAMES_NEGATIVE, grammar.ACTION_SLOTS, 10, -1, "action", rng)
    out += _fixed(grammar.EXTRA_POSITIVE_IDIOMS, 1, "idiom")
    out += _fixed(grammar.EXTRA_NEGATIVE_IDIOMS, -1, "idiom")
    commands = [
        f"{verb} {obj}" for verb in grammar.NEUTRAL_VERBS for obj in grammar.NEUTRAL_OBJECTS
    ]
    out += _fixed(rng.sample(commands, 60), 0, "neutral")
    out += _fixed(grammar.NEUTRAL_REMARKS, 0, "neutral")
    out += _sampled(grammar.NEUTRAL, grammar.NEUTRAL_SLOTS, 10, 0, "neutral", rng)
    # Added after the dev-list revision: appended last, so the earlier samples stay the same.
    steadier = grammar.COMPARISON_SLOTS | {"cmp": grammar.STEADIER}
    shakier = grammar.COMPARISON_SLOTS | {"cmp": grammar.SHAKIER}
    out += _sampled(grammar.COMPARISONS, steadier, 12, 1, "comparison", rng)
    out += _sampled(
        grammar.COMPARISONS_NEGATIVE, grammar.COMPARISON_SLOTS, 12, -1, "comparison", rng
    )
    # the same frames with a worse state: criticism
    out += _sampled(grammar.COMPARISONS[4:], shakier, 12, -1, "comparison", rng)
    for marks, label in ((grammar.HIGH_MARKS, 1), (grammar.LOW_MARKS, -1)):
        for pattern in grammar.MARK_FRAMES:
            for of, numbers in marks.items():
                out += _fixed((pattern.format(n=n, of=of) for n in numbers), label, "marks")
    instructions = [
        f"{verb} {obj} {manner}"
        for verb in grammar.INSTRUCTION_VERBS
        for obj in grammar.INSTRUCTION_OBJECTS
        for manner in grammar.MANNERS
    ]
    out += _fixed(rng.sample(instructions, 60), 0, "neutral")
    out += _sampled(grammar.NEUTRAL_REQUESTS, grammar.REQUEST_SLOTS, 8, 0, "neutral", rng)
    # Third round, appended last for the same reason.
    out += _sampled(grammar.LEVELLING_FRAMES, {"act": grammar.LEVELLING}, 8, -1, "correction", rng)
    out += _sampled(grammar.NEVER_FAILED, grammar.ACTION_SLOTS, 8, 1, "action", rng)
    out += _sampled(grammar.IT_FAILED, grammar.ACTION_SLOTS, 8, -1, "action", rng)
    out += _fixed(grammar.MORE_POSITIVE_IDIOMS, 1, "idiom")
    out += _fixed(grammar.MORE_NEGATIVE_IDIOMS, -1, "idiom")
    out += _frames(grammar.HEDGES_MORE, grammar.POSITIVE_WORDS[:16], 1, "hedge", rng)
    out += _frames(grammar.HEDGES_MORE, grammar.NEGATIVE_WORDS[:12], -1, "hedge", rng)
    out += _sampled(grammar.SESSION_REMARKS, grammar.SESSION_SLOTS, 8, 0, "neutral", rng)
    # Fourth round, appended last for the same reason.
    out += _frames(grammar.TARGET_FRAMES, grammar.TARGET_STATES, 1, "praise", rng)
    out += _sampled(grammar.NEGATED_TARGET_FRAMES, grammar.TARGET_SLOTS, 7, -1, "negated", rng)
    out += _sampled(grammar.BARELY_FRAMES, grammar.BARELY_SLOTS, 8, 1, "action", rng)
    out += _sampled(grammar.DONT_FRAMES, {"dont": grammar.DONT_VERBS}, 6, -1, "action", rng)
    out += _sampled(grammar.MATCHING, grammar.MATCHING_SLOTS, 8, -1, "correction", rng)
    out += _sampled(grammar.RETRY_BETTER, grammar.RETRY_SLOTS, 6, -1, "retry", rng)
    out += _fixed(grammar.MORE_POSITIVE_IDIOMS_2, 1, "idiom")
    out += _fixed(grammar.MORE_NEGATIVE_IDIOMS_2, -1, "idiom")
    out += _sampled(grammar.PERSONAL_REMARKS, grammar.PERSONAL_SLOTS, 6, 0, "neutral", rng)
    # Fifth round, appended last for the same reason.
    out += _frames(grammar.TARGET_DENIED, grammar.TARGET_STATES, -1, "negated", rng)
    out += _frames(grammar.TARGET_INTENSIFIED, grammar.TARGET_STATES, 1, "praise", rng)
    out += _sampled(grammar.NOTHING_HAPPENED, grammar.NOTHING_SLOTS, 8, 1, "action", rng)
    out += _sampled(grammar.COULD_BE, {"cmp": grammar.STEADIER}, 9, -1, "hedge", rng)
    out += _sampled(grammar.NOT_SO, {"much": grammar.NOT_SO_WORDS}, 8, -1, "correction", rng)
    out += _sampled(grammar.TIMING, grammar.TIMING_SLOTS, 6, -1, "criticism", rng)
    out += _sampled(grammar.QUALIFIED_PRAISE, grammar.QUALIFIED_SLOTS, 8, 1, "hedge", rng)
    out += _fixed(grammar.EXCLAMATIONS_POSITIVE_2, 1, "exclamation")
    out += _fixed(grammar.MORE_NEGATIVE_IDIOMS_3, -1, "idiom")
    out += _sampled(grammar.MORE_POSITIVE_IDIOMS_3, {"aim": grammar.AIMS}, 6, 1, "idiom", rng)
    out += _sampled(grammar.TASK_QUESTIONS, grammar.TASK_QUESTION_SLOTS, 6, 0, "neutral", rng)
    return out


def surface_variants(text: str, rng: random.Random) -> list[str]:
    """ASR-style spellings of a text: capitalised and punctuated, a filler, a repetition."""
    capitalised = text[:1].upper() + text[1:]
    variants = [
        capitalised + rng.choice((".", "!", "?", "")),
        f"{rng.choice(grammar.FILLERS)}, {text}",
    ]
    words = text.split()
    if 1 <= len(words) <= 3:
        variants.append(f"{text}, {text}")
    return variants


@dataclass
class GeneratedSet:
    """Normalised, deduplicated utterances and what was dropped on the way."""

    utterances: list[Utterance]
    variants_collapsed: int  # surface variants that normalised to an earlier text
    conflicts: int  # texts generated with two different labels (first label kept)
    excluded: int  # dropped by the exclusion rule (evaluation texts)

    def counts(self) -> dict[str, dict[str, int]]:
        """``{kind: {label: n}}``."""
        table: dict[str, dict[str, int]] = {}
        for (kind, label), n in sorted(Counter((u.kind, u.label) for u in self.utterances).items()):
            table.setdefault(kind, {})[str(label)] = n
        return table


def generate(excludes=None, seed: int = 0, repetitions: bool = True) -> GeneratedSet:
    """The training utterances, normalised and deduplicated, in a deterministic order.

    Args:
        excludes: ``text -> bool``, true for texts that must not be trained on.
        seed: seeds the slot sampling and the surface variants.
        repetitions: also generate the "good job, good job" repetition variants.
    """
    rng = random.Random(seed)
    seen: dict[str, int] = {}
    kept: list[Utterance] = []
    collapsed = conflicts = excluded = 0
    for base in base_utterances(seed):
        texts = [base.text] + surface_variants(base.text, rng)
        if not repetitions:
            texts = texts[:3]
        for number, text in enumerate(texts):
            key = normalize(text)
            if not key:
                continue
            if key in seen:
                conflicts += seen[key] != base.label
                collapsed += number > 0
                continue
            seen[key] = base.label
            if excludes is not None and excludes(key):
                excluded += 1
                continue
            kept.append(Utterance(key, base.label, base.kind))
    return GeneratedSet(kept, collapsed, conflicts, excluded)
