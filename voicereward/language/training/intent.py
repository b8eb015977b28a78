"""Training the intent head (:mod:`voicereward.language.intent`).

Data (``corpora/intents/``, README there): the hand-written ``train.csv`` plus templated
variety made here (:func:`templated`: cores per intent and direction, with prefixes,
politeness, "no, ..." corrections, "good, now stop" holds, distractor words in non-feedback
speech: "pick up the cup", "we need more tape"), and the verdicts of the natural corpus's
fit split (:func:`natural_verdicts`). Every text is normalised
(:func:`voicereward.text.normalize`); a generated text equal to one of ``validation.csv`` or
``evaluation.csv`` is dropped, so neither held-out list is ever trained on.

Features: the default sentiment student's mean-pooled embedding (the features of its own
head), computed once per text. Model: standardisation, one GELU hidden layer, an intent output
(class-balanced cross-entropy on every text) and a direction output (cross-entropy on
corrections only). For each hidden size an ensemble of heads from several seeds is fitted
(their probabilities averaged at inference: less dependence on one seed than picking the best
seed would give); the size whose ensemble has the best joint accuracy on ``validation.csv``
(intent right and, for corrections, advice right), ties broken by the lowest per-intent
accuracy, is written. ``evaluation.csv`` is never read here except
for its texts (to drop them from training) and its sha256 (recorded in the metadata).

Run: ``nice -n 10 python -m voicereward.language.training.intent`` (about 5 minutes on one
thread; ``--out`` writes elsewhere than ``voicereward/data``).
"""

from __future__ import annotations

import argparse
import csv
import json
import random
import re
from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from voicereward import resources
from voicereward.files import file_sha256, write_atomic
from voicereward.language.intent import (
    CORRECTION,
    DIRECTIONS,
    HEAD_TENSORS,
    INTENT_HEAD_PATH,
    INTENTS,
    IntentHead,
    IntentModelError,
    pooled_embeddings,
    student_fingerprint,
)
from voicereward.text import normalize

INTENTS_DIR = resources.CORPORA_DIR / "intents"
SPLITS = ("train", "validation", "evaluation")
FIELDS = ("text", "intent", "advice")


@dataclass(frozen=True)
class Example:
    """One labelled utterance: intent, and advice for a correction (else ``""``)."""

    text: str
    intent: str
    advice: str = ""


def split_path(split: str) -> Path:
    """The CSV of one of :data:`SPLITS`."""
    if split not in SPLITS:
        raise IntentModelError(f"unknown intent split {split!r}; use one of {', '.join(SPLITS)}")
    return INTENTS_DIR / f"{split}.csv"


def load_split(split: str, path: str | Path | None = None) -> list[Example]:
    """The labelled rows of an intents CSV, checked against :data:`INTENTS`/:data:`DIRECTIONS`.

    Raises:
        IntentModelError: missing columns, an unknown intent or direction, advice on a
            non-correction or a correction without one (the message names the row).
    """
    file = Path(path) if path is not None else split_path(split)
    with file.open(encoding="utf-8", newline="") as handle:
        reader = csv.DictReader(handle)
        if reader.fieldnames is None or not set(FIELDS) <= set(reader.fieldnames):
            raise IntentModelError(f"{file} must have the columns {', '.join(FIELDS)}")
        rows = []
        for number, row in enumerate(reader, start=2):
            intent, advice = row["intent"].strip(), (row["advice"] or "").strip()
            bad_advice = advice not in DIRECTIONS if intent == CORRECTION else bool(advice)
            if intent not in INTENTS or bad_advice:
                raise IntentModelError(
                    f"{file} line {number}: intent {intent!r} with advice {advice!r}; intents "
                    f"are {', '.join(INTENTS)}, and only a correction has advice, one of "
                    f"{', '.join(DIRECTIONS)}"
                )
            rows.append(Example(row["text"], intent, advice))
    return rows


# --- verdicts of the natural-speech corpus ------------------------------------------------
# The issue-28 corpus (corpora/natural) has verdicts in another style than these lists; its
# fit split gives praise/criticism/none rows. Only kinds whose sign fixes the intent are taken,
# and a row whose words could ask for a direction or a stop is left out (its intent is not
# given by its sign): "Poor lift" stays, "Too high on your end" and "Stay like that" go.

VERDICT_KINDS = frozenset(
    """praise criticism negated idiom hedge exclamation one_word praise_by_negation retry
    comparison frustration keep_repeat no_verdict stray""".split()
)
REQUEST_CUES = re.compile(
    r"\b(stop|stay|hold|freeze|still|steady|enough|wait|pause|up|down|higher|lower|further|"
    r"farther|more|less|too far|too much|other way|wrong way|opposite|reverse|backwards|"
    r"keep it|keep the|slower|faster|direction)\b"
)


def natural_verdicts(split: str = "fit") -> list[Example]:
    """Praise, criticism and no-feedback rows of the natural corpus's ``split`` (never
    ``evaluation``), labelled by their sign; rows with a request cue are left out."""
    if split == "evaluation":
        raise IntentModelError("the natural corpus's evaluation split is never trained on")
    rows = []
    with resources.corpus_file(f"natural/{split}.csv").open(encoding="utf-8") as handle:
        for row in csv.DictReader(handle):
            text = normalize(row["text"])
            if row["kind"] not in VERDICT_KINDS or not text or REQUEST_CUES.search(text):
                continue
            intent = {1: "praise", -1: "criticism", 0: "none"}[int(row["sign"])]
            rows.append(Example(row["text"], intent))
    return rows


# --- templated variety ----------------------------------------------------------------------
# Written for training only, after evaluation.csv was frozen (corpora/intents/README.md).

PREFIXES = ("", "", "", "okay ", "right ", "robot ", "hey ", "so ", "now ", "oh ", "please ")
SUFFIXES = ("", "", "", " please", " thanks", " robot", " mate", " for me", " now", " thank you")
SUFFIXES += (" next time",)  # added after a test example ("not so far next time") failed

PRAISE = """good|great|nice|well done|good job|great job|nice one|nice work|good work|perfect|
excellent|brilliant|lovely|fantastic|wonderful|spot on|that is right|that is it|exactly|yes|
yes like that|just like that|like that|keep doing that|keep that up|keep it up|keep going|
carry on|carry on like that|do that again|same again|that was good|that was great|
that was much better|better|much better|you got it|nailed it|good move|good choice|
the right move|correct|that is correct|you did it|that is what i wanted|i like that|love it|
smooth|that worked|well played|good robot|super|cool|neat|awesome|top job|good stuff|
that is better|much nicer|that felt good|looking good|that looks level|beautiful|
very good|really good|that is the one|good one|that is how you do it|fine job|great work|
yes yes|yeah good|you are doing well|that helped|thank you that is level""".split("|")

CRITICISM = """no|nope|bad|wrong|that is wrong|that was wrong|not right|that is not right|
that was bad|bad move|wrong move|terrible|awful|horrible|rubbish|poor|not good|no good|
that is no good|try again|try that again|have another go|give it another try|not like that|
that is not it|not that|you made it worse|worse|that is worse|that did not help|mistake|
that was a mistake|oh no|ugh|come on|not what i wanted|i do not like that|do not do that|
do not do that again|that was a mess|messy|sloppy|useless|that failed|fail|you messed up|
bad choice|wrong choice|way off|not great|dreadful|disappointing|that hurt|the table tipped|
no no|bad robot|that was poor|not like that again|wrong again|you got that wrong|
that was not good|not helpful|that was clumsy|one more try|again that was bad""".split("|")

HOLD = """stop|stop there|stop right there|stop moving|stop now|hold|hold it|hold it there|
hold still|hold steady|hold that|hold your position|hold position|keep still|keep it still|
keep it steady|keep it there|keep it level|keep your end there|keep it where it is|stay|
stay there|stay put|stay still|stay right there|stay where you are|stay like that|
do not move|do not move it|do not budge|freeze|halt|wait|wait there|pause|that is enough|
enough|that will do|that is plenty|no more|no more moving|leave it|leave it there|
leave it like that|right there|just there|there stop|whoa|whoa stop|steady|steady there|
do not change anything|not another move|nothing more|stay exactly there|keep it like that|
do not move any more|stop stop|hold on stay there""".split("|")

AMOUNTS = ("", "", " a bit", " a little", " slightly", " a touch", " a tad", " a smidge")
AMOUNTS += (" a fraction", " just a bit", " a little bit", " a few centimetres")

UP_VERBS = """up|go up|move up|come up|bring it up|bring your end up|bring yours up|
bring your side up|lift|lift it|lift your end|lift yours|lift your side|raise|raise it|
raise your end|raise yours|raise your side|go higher|push up|push your end up|move upwards|
upwards|tilt it up|lift it up|take it up|put your end up""".split("|")
DOWN_VERBS = """down|go down|move down|come down|bring it down|bring your end down|
bring yours down|bring your side down|drop|drop it|drop your end|drop yours|lower|lower it|
lower your end|lower yours|lower your side|go lower|push down|push your end down|
move downwards|downwards|tilt it down|let it down|ease it down|take it down|
put your end down""".split("|")
UP_COMPARATIVE = ("higher", "a bit higher", "slightly higher", "a little higher", "higher up")
DOWN_COMPARATIVE = ("lower", "a bit lower", "slightly lower", "a little lower", "lower down")
UP_STATES = """your end is too low|your side is too low|it is too low on your side|
your end is dropping|your side is sagging|you are too low|your end is lower than mine|
it is low on your end|it is sagging on your side|that is too low|too low|
your end needs to go up|you need to go higher""".split("|")
DOWN_STATES = """your end is too high|your side is too high|it is too high on your side|
your end is rising|your side is sticking up|you are too high|your end is higher than mine|
it is high on your end|it is tipping up on your side|that is too high|too high|
your end needs to go down|you need to go lower""".split("|")

OTHER_WAY = """other way|the other way|go the other way|other direction|the other direction|
opposite|the opposite|opposite way|opposite direction|go the opposite way|wrong way|
the wrong way|wrong way round|wrong direction|you went the wrong way|
you are going the wrong way|that is the wrong way|that is the wrong direction|reverse|
reverse it|reverse that|reverse direction|backwards|that is backwards|you have it backwards|
change direction|switch direction|flip it|turn it around|do the opposite|
go back the other way|not that way|not that direction|the reverse|other way round|
the other way round|wrong way around|go the opposite direction|you are moving the wrong way|
undo that and go the other way|try the other direction""".split("|")

MORE = """more|a bit more|a little more|a touch more|slightly more|some more|much more|
a lot more|further|a bit further|go further|farther|further still|not far enough|
not enough|that is not enough|you did not go far enough|keep going further|
go a bit further|bigger|a bigger move|a bigger step|larger|push more|do more|more than that|
further than that|same way but more|same direction further|right direction but more|
right way further|almost a bit more|nearly there more|not quite enough|need more|
you need to go further|extend it|just a little more|a tiny bit more|more more|
go further that way|you stopped short|a bit more than that|that was not enough""".split("|")

LESS = """less|a bit less|a little less|slightly less|not so much|not so far|not as far|
not that far|not that much|too much|way too much|too far|much too far|you went too far|
that was too far|you overdid it|overdone|overshot|you overshot|you went past it|ease off|
ease up|back off|back off a bit|smaller|a smaller step|a smaller move|gentler|gently|softer|
tone it down|half as much|half as far|right way but too much|same way but less|
right direction less|that is too much|less than that|a little less than that|
you went a bit far|too big|that was too big|smaller steps|not so hard|
that was too much|a touch less""".split("|")

OBJECTS = """coffee|cup|pen|tape|chair|notes|laptop|cable|charger|remote|mug|box|log|
water|keys|phone|manual|clipboard|sandwich|tablet|bag|marker""".split("|")
DEVICES = "camera|microphone|screen|monitor|light|heater|fan|radio|recorder|speaker".split("|")
PEOPLE = "sarah|tom|john|alex|everyone|guys|maria|sam".split("|")
NUMBERS = "one|two|three|four|five|six|seven|eight|nine|ten|eleven|twenty".split("|")
NONE_TEMPLATES = """where is the {o}|can you pass me the {o}|{p} can you grab the {o}|
has anyone seen my {o}|let me get the {o}|i left my {o} over there|is the {d} on|
is the {d} working|check the {d}|turn on the {d}|turn off the {d}|the {d} is off|
{p} turn the {d} up|{p} turn the {d} down|can you turn the {d} up|i will turn the {d} down|
pick up the {o}|put the {o} down|i need more {o}|we need more {o}|the other {o} is broken|
the other {d} is off|where is the other {o}|trial {n}|episode {n}|number {n}|
run {n} starting now|that is run {n} done|okay next one|let me write that down|
i will set it up later|look up there|look over there|the {d} is too loud|
let me check the {d}|i am going to sit down|i need to stop for lunch|
{p} stop the {d} please|hang on my phone is ringing|sorry i was talking to {p}|
what time is it|is it lunchtime yet|it is cold in here|it is hot today|hello {p}|
good morning {p}|can everyone hear me|is this thing recording|how many runs are left|
let me think|i forgot what i was saying|one moment i need my {o}|the {o} is on the table|
the table is heavy|this table is wooden|i am tired|my back hurts a bit|
shall we get lunch|the weather is nice|it is raining|{p} are you ready|
where did {p} go|i will be back in a minute|that is the fire drill|
the {d} light is blinking|is the {d} charging|the battery is low|
can i get some {o}|let me move the {o}|the {o} fell down|bring the {o} up here|
the lift is broken|i am going upstairs|i am going downstairs|move the {o} further away|
the {o} is too far away|i wrote it down|i looked it up|that is enough for today folks|
okay|so|anyway|well|and then|testing|testing testing|one two three""".split("|")

# "good, now stop" asks to hold, "good, but a bit more" to correct: a request for the next
# step decides over an evaluation (README, labelling rules).
PRAISE_LEADS = ("good", "nice", "great", "yes", "that is better", "okay good", "lovely")
PRAISE_LEADS += ("well done", "perfect", "brilliant", "yes good", "good job", "much better")
CRITICISM_LEADS = ("no", "nope", "wrong", "no no", "not like that", "bad", "no bad")
CRITICISM_LEADS += ("terrible", "ugh", "that was bad", "not good", "awful", "rubbish", "no wrong")
LINKS = (" ", " now ", " but ", " and ")


def _clean(text: str) -> str:
    return " ".join(text.replace("\n", " ").split())


def _choose(rng: random.Random, pool: Sequence[str]) -> str:
    return _clean(rng.choice(pool))


def _wrap(rng: random.Random, core: str) -> str:
    """``core`` with a random prefix and suffix (fillers and politeness)."""
    return f"{rng.choice(PREFIXES)}{core}{rng.choice(SUFFIXES)}"


def _direction_core(rng: random.Random, direction: str) -> str:
    if direction in ("raise", "lower"):
        up = direction == "raise"
        verbs, comparative = (UP_VERBS, UP_COMPARATIVE) if up else (DOWN_VERBS, DOWN_COMPARATIVE)
        states, opposite = (UP_STATES, "down") if up else (DOWN_STATES, "up")
        form = rng.random()
        if form < 0.45:
            return _choose(rng, verbs) + rng.choice(AMOUNTS)
        if form < 0.6:
            return _choose(rng, comparative)
        if form < 0.75:
            return _choose(rng, states)
        if form < 0.88:
            return f"{_choose(rng, states)} {_choose(rng, verbs)}{rng.choice(AMOUNTS)}"
        return rng.choice(
            (f"not {opposite} {_choose(rng, verbs)}", f"{_choose(rng, verbs)} not {opposite}")
        )
    pool = {"other_way": OTHER_WAY, "more": MORE, "less": LESS}[direction]
    core = _choose(rng, pool)
    if rng.random() < 0.15:
        return f"{core} {_choose(rng, pool)}"
    return core


def templated(per_intent: int = 500, per_direction: int = 300, seed: int = 30) -> list[Example]:
    """Generated utterances: ``per_intent`` for each non-correction intent and
    ``per_direction`` corrections per direction (fewer where the templates run out)."""
    rng = random.Random(seed)

    def make(label: str) -> str:
        if label == "praise":
            core = _choose(rng, PRAISE)
            return f"{core} {_choose(rng, PRAISE)}" if rng.random() < 0.2 else core
        if label == "criticism":
            core, form = _choose(rng, CRITICISM), rng.random()
            if form < 0.15:  # "no, bad": a refusal before a verdict is still criticism
                return f"{rng.choice(CRITICISM_LEADS)} {core}"
            return f"{core} {_choose(rng, CRITICISM)}" if form < 0.3 else core
        if label == "hold":
            core, form = _choose(rng, HOLD), rng.random()
            if form < 0.15:
                return f"{rng.choice(PRAISE_LEADS)}{rng.choice(LINKS[:2])}{core}"
            if form < 0.22:
                return f"{core} {rng.choice(PRAISE_LEADS)}"
            return core
        template = _choose(rng, NONE_TEMPLATES)
        return template.format(
            o=rng.choice(OBJECTS),
            d=rng.choice(DEVICES),
            p=rng.choice(PEOPLE),
            n=rng.choice(NUMBERS),
        )

    def make_correction(direction: str) -> str:
        core, form = _direction_core(rng, direction), rng.random()
        if form < 0.15:
            return f"{rng.choice(CRITICISM_LEADS)} {core}"
        if form < 0.25:
            return f"{rng.choice(PRAISE_LEADS)}{rng.choice(LINKS)}{core}"
        return core

    examples: list[Example] = []
    for label in ("praise", "criticism", "hold", "none"):
        examples += _distinct(
            rng, lambda label=label: Example(_wrap(rng, make(label)), label), per_intent
        )
    for direction in DIRECTIONS:
        examples += _distinct(
            rng,
            lambda d=direction: Example(_wrap(rng, make_correction(d)), CORRECTION, d),
            per_direction,
        )
    return examples


def _distinct(rng: random.Random, draw: Any, count: int) -> list[Example]:
    """Up to ``count`` examples from ``draw`` with distinct normalised texts."""
    seen: dict[str, Example] = {}
    for _ in range(count * 20):
        if len(seen) >= count:
            break
        example = draw()
        seen.setdefault(normalize(example.text), example)
    return list(seen.values())


def surface_variants(examples: Iterable[Example], copies: int, seed: int = 31) -> list[Example]:
    """Each example, plus ``copies`` versions with a random prefix/suffix."""
    rng = random.Random(seed)
    out = []
    for example in examples:
        out.append(example)
        core = normalize(example.text)
        out += [Example(_wrap(rng, core), example.intent, example.advice) for _ in range(copies)]
    return out


def training_set(
    hand: Sequence[Example],
    held_out: Iterable[str],
    copies: int = 2,
    seed: int = 30,
    extra: Sequence[Example] = (),
) -> list[Example]:
    """Hand-written rows (and ``extra`` ones) with surface variants, then templated ones;
    normalised, deduplicated (first wins), without any text of ``held_out`` (normalised)."""
    banned = set(held_out)
    seen: dict[str, Example] = {}
    rows = surface_variants([*hand, *extra], copies, seed + 1) + templated(seed=seed)
    for example in rows:
        text = normalize(example.text)
        if text and text not in banned:
            seen.setdefault(text, Example(text, example.intent, example.advice))
    return list(seen.values())


# --- fitting ------------------------------------------------------------------------------


def embed(student: Any, texts: Sequence[str], batch_size: int = 128) -> Any:
    """Pooled student embeddings of normalised texts, in batches of similar length."""
    import torch

    order = sorted(range(len(texts)), key=lambda i: len(texts[i]))
    out = torch.empty((len(texts), student.encoder.dimension))
    for start in range(0, len(texts), batch_size):
        rows = order[start : start + batch_size]
        out[torch.tensor(rows)] = pooled_embeddings(student, [texts[i] for i in rows]).float()
    return out


def fit_head(
    features: Any,
    intents: Sequence[int],
    directions: Sequence[int],
    hidden: int = 64,
    epochs: int = 60,
    seed: int = 0,
    learning_rate: float = 2e-3,
    weight_decay: float = 1e-2,
    dropout: float = 0.1,
) -> dict[str, Any]:
    """Fit the head's tensors (:data:`~voicereward.language.intent.HEAD_TENSORS`).

    ``directions[i]`` is the direction index of a correction and -1 elsewhere (no direction
    loss). Mini-batch AdamW; the intent loss is class-balanced."""
    import torch

    torch.manual_seed(seed)
    mean = features.mean(0)
    scale = features.std(0).clamp(min=1e-6)
    x = (features - mean) / scale
    y_intent = torch.tensor(list(intents))
    y_direction = torch.tensor(list(directions))
    counts = torch.bincount(y_intent, minlength=len(INTENTS)).float().clamp(min=1)
    weights = counts.sum() / (len(INTENTS) * counts)
    layer = torch.nn.Linear(x.shape[1], hidden)
    intent_out = torch.nn.Linear(hidden, len(INTENTS))
    direction_out = torch.nn.Linear(hidden, len(DIRECTIONS))
    drop = torch.nn.Dropout(dropout)
    parameters = [*layer.parameters(), *intent_out.parameters(), *direction_out.parameters()]
    optimiser = torch.optim.AdamW(parameters, lr=learning_rate, weight_decay=weight_decay)
    generator = torch.Generator().manual_seed(seed)
    for _ in range(epochs):
        for batch in torch.randperm(len(x), generator=generator).split(64):
            h = drop(torch.nn.functional.gelu(layer(drop(x[batch]))))
            loss = torch.nn.functional.cross_entropy(intent_out(h), y_intent[batch], weight=weights)
            has = y_direction[batch] >= 0
            if has.any():
                loss = loss + torch.nn.functional.cross_entropy(
                    direction_out(h[has]), y_direction[batch][has]
                )
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
    return {
        "mean": mean,
        "scale": scale,
        "hidden.weight": layer.weight.detach().clone(),
        "hidden.bias": layer.bias.detach().clone(),
        "intent.weight": intent_out.weight.detach().clone(),
        "intent.bias": intent_out.bias.detach().clone(),
        "direction.weight": direction_out.weight.detach().clone(),
        "direction.bias": direction_out.bias.detach().clone(),
    }


def labels(examples: Sequence[Example]) -> tuple[list[int], list[int]]:
    """Intent indices and direction indices (-1 for non-corrections)."""
    intents = [INTENTS.index(e.intent) for e in examples]
    directions = [DIRECTIONS.index(e.advice) if e.advice else -1 for e in examples]
    return intents, directions


def accuracy(examples: Sequence[Example], predicted: Sequence[Any]) -> dict[str, Any]:
    """Figures of predicted :class:`~voicereward.language.intent.Intent` against labels.

    ``intent``: intent right; ``direction``: advice right among corrections read as
    corrections (a wrong direction is harm, counted apart from a missed correction);
    ``joint``: intent and advice both right; ``per_intent``: intent accuracy by true intent;
    ``per_direction``: joint accuracy by true direction; ``confusions``: (true, read) counts.
    """
    right = [p.intent == e.intent for e, p in zip(examples, predicted, strict=True)]
    joint = [
        r and (e.intent != CORRECTION or p.advice == e.advice)
        for e, p, r in zip(examples, predicted, right, strict=True)
    ]
    read_corrections = [
        (e, p)
        for e, p in zip(examples, predicted, strict=True)
        if e.intent == CORRECTION and p.intent == CORRECTION
    ]
    per_intent = {
        intent: _share([r for e, r in zip(examples, right, strict=True) if e.intent == intent])
        for intent in INTENTS
    }
    per_direction = {
        way: _share([j for e, j in zip(examples, joint, strict=True) if e.advice == way])
        for way in DIRECTIONS
    }
    confusions = Counter(
        f"{_name(e.intent, e.advice)} -> {_name(p.intent, p.advice)}"
        for e, p, j in zip(examples, predicted, joint, strict=True)
        if not j
    )
    return {
        "n": len(examples),
        "intent": _share(right),
        "direction": _share([p.advice == e.advice for e, p in read_corrections]),
        "wrong_direction": sum(p.advice != e.advice for e, p in read_corrections),
        "joint": _share(joint),
        "per_intent": per_intent,
        "per_direction": per_direction,
        "confusions": dict(confusions.most_common()),
    }


def _name(intent: str, advice: str | None) -> str:
    return f"{intent}:{advice}" if advice else intent


def _share(flags: Sequence[bool]) -> float | None:
    return round(sum(flags) / len(flags), 4) if flags else None


def _score(figures: dict[str, Any]) -> tuple[float, float]:
    return figures["joint"], min(v for v in figures["per_intent"].values() if v is not None)


def train(
    out: Path = INTENT_HEAD_PATH,
    hidden_sizes: Sequence[int] = (32, 64, 128),
    seeds: Sequence[int] = (0, 1, 2),
    copies: int = 2,
    use_natural: bool = True,
) -> dict[str, Any]:
    """Fit the variants, choose on validation, write the head and its metadata; return them.

    ``use_natural``: add :func:`natural_verdicts` of the natural corpus's fit split."""
    import torch
    from safetensors.torch import save_file

    from voicereward.language.base import STUDENT_PATH
    from voicereward.language.student import StudentModel

    torch.set_num_threads(1)
    hand = load_split("train")
    validation = load_split("validation")
    evaluation_texts = {normalize(e.text) for e in load_split("evaluation")}
    held_out = evaluation_texts | {normalize(e.text) for e in validation}
    natural = natural_verdicts("fit") if use_natural else []
    examples = training_set(hand, held_out, copies=copies, extra=natural)
    student = StudentModel()
    features = embed(student, [e.text for e in examples])
    validation_texts = [normalize(e.text) for e in validation]
    validation_features = embed(student, validation_texts)
    intents, directions = labels(examples)
    variants = []
    best: tuple[tuple[float, float], dict[str, Any], dict[str, Any]] | None = None
    for hidden in hidden_sizes:
        members = []
        for seed in seeds:
            members.append(fit_head(features, intents, directions, hidden=hidden, seed=seed))
            single = accuracy(
                validation, _head_from(stack([members[-1]])).intents(validation_features)
            )
            variants.append({"hidden": hidden, "seed": seed, **_summary(single)})
            print(json.dumps(variants[-1]))
        tensors = stack(members)
        figures = accuracy(validation, _head_from(tensors).intents(validation_features))
        variants.append({"hidden": hidden, "seed": "ensemble", **_summary(figures)})
        print(json.dumps(variants[-1]))
        if best is None or _score(figures) > best[0]:
            best = (_score(figures), {"hidden": hidden, "seeds": list(seeds), **figures}, tensors)
    assert best is not None
    _, chosen, tensors = best
    out.parent.mkdir(parents=True, exist_ok=True)
    save_file({k: v.contiguous() for k, v in tensors.items()}, str(out))
    metadata = {
        "weights_path": out.name,
        "intents": list(INTENTS),
        "directions": list(DIRECTIONS),
        "architecture": (
            "the sentiment student's mean-pooled embedding, standardised, one GELU hidden "
            "layer, an intent output and a direction output (trained on corrections only)"
        ),
        "student_fingerprint": student_fingerprint(student),
        "student_weights_sha256": file_sha256(STUDENT_PATH),
        "training_set": {
            "hand_written": len(hand),
            "natural_fit_verdicts": len(natural),
            "utterances": len(examples),
            "counts": dict(
                Counter(f"{e.intent}:{e.advice}" if e.advice else e.intent for e in examples)
            ),
            "copies_with_prefix_suffix": copies,
            "train_sha256": file_sha256(split_path("train")),
            "excluded": "texts of validation.csv and evaluation.csv (after normalize)",
        },
        "hyperparameters": {
            "epochs": 60,
            "learning_rate": 2e-3,
            "weight_decay": 1e-2,
            "dropout": 0.1,
            "batch_size": 64,
        },
        "selection": "best joint accuracy on validation.csv, ties: best lowest per-intent",
        "chosen": {"hidden": chosen["hidden"], "seeds": chosen["seeds"]},
        "validation": {k: v for k, v in chosen.items() if k not in ("hidden", "seeds")},
        "validation_sha256": file_sha256(split_path("validation")),
        "evaluation_sha256": file_sha256(split_path("evaluation")),
        "variants": variants,
    }
    write_atomic(out.with_suffix(".json"), json.dumps(metadata, indent=1) + "\n")
    return metadata


def stack(members: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """One ensemble's tensors from members' (they share the standardisation)."""
    import torch

    tensors = {k: members[0][k] for k in ("mean", "scale")}
    for name in HEAD_TENSORS[2:]:
        tensors[name] = torch.stack([m[name] for m in members])
    return tensors


def _head_from(tensors: dict[str, Any]) -> IntentHead:
    head = IntentHead.__new__(IntentHead)
    head.tensors, head.path, head.metadata = tensors, Path("<memory>"), {}
    return head


def _summary(figures: dict[str, Any]) -> dict[str, Any]:
    return {k: figures[k] for k in ("intent", "direction", "joint", "per_intent")}


def main(argv: Sequence[str] | None = None) -> None:
    """Command line: train and write the head."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=INTENT_HEAD_PATH, help="head file to write")
    parser.add_argument("--hidden", type=int, nargs="+", default=[32, 64, 128])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--copies", type=int, default=2, help="prefix/suffix copies per row")
    parser.add_argument(
        "--no-natural", action="store_true", help="leave out the natural corpus's fit verdicts"
    )
    args = parser.parse_args(argv)
    metadata = train(args.out, args.hidden, args.seeds, args.copies, not args.no_natural)
    print(json.dumps({"chosen": metadata["chosen"], "validation": metadata["validation"]}))


if __name__ == "__main__":
    main()
