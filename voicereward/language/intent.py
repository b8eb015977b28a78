"""What the trainer wants: the intent of an utterance and, for corrections, its advice.

The vocabulary is fixed here, in one place, for the language model that reads intents and for
the learners that use the advice (:mod:`voicereward.rl.advice`).

The reader is a small head on the default sentiment student's pooled sentence embedding
(:mod:`voicereward.language.student`): the same MiniLM pass that gives the sentiment score
gives the intent, so reading intents beside scores costs one extra ``[384 x 64]`` product.
The head (``voicereward/data/intent_head.safetensors``, metadata in the ``.json`` beside it)
is a small ensemble (members fitted from different seeds, probabilities averaged), each with
one hidden layer and two outputs: the intent (:data:`INTENTS`) and the direction
(:data:`DIRECTIONS`, trained on corrections only, read only when the intent is
``correction``). How it is trained: :mod:`voicereward.language.training.intent`.

The head was fitted on one student's embeddings; its metadata records a fingerprint of that
student's head weights and loading it beside another student raises
:class:`IntentModelError` (retrain the head, a few minutes on a CPU), rather than reading
intents from embeddings it never saw.
"""

from __future__ import annotations

import hashlib
import json
import threading
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from voicereward.language.base import (
    DATA_DIR,
    STUDENT_MODEL,
    SentimentModelError,
    clip_score,
    normalised_texts,
)

if TYPE_CHECKING:
    from voicereward.language.student import StudentModel

INTENTS: tuple[str, ...] = ("praise", "criticism", "correction", "hold", "none")
"""``praise``/``criticism``: an evaluation of what the robot just did; ``correction``: what
it should have done instead (a direction, :data:`DIRECTIONS`); ``hold``: stop moving, keep
still; ``none``: speech not meant as feedback."""

DIRECTIONS: tuple[str, ...] = ("raise", "lower", "other_way", "more", "less")
"""A correction's advice. ``raise``/``lower``: move the robot's end up/down; ``other_way``,
``more``, ``less``: relative to the robot's last action (the opposite direction, further the
same way, less far the same way)."""

CORRECTION = "correction"
NO_INTENT = "none"
INTENT_HEAD_PATH = DATA_DIR / "intent_head.safetensors"
INTENT_META_PATH = DATA_DIR / "intent_head.json"
# The tensors of a head file: the feature standardisation (mean, scale) and, stacked along a
# first "member" dimension, the hidden layer and two outputs of each member of the ensemble
# (heads fitted from different seeds; their probabilities are averaged).
HEAD_TENSORS = (
    "mean",
    "scale",
    "hidden.weight",
    "hidden.bias",
    "intent.weight",
    "intent.bias",
    "direction.weight",
    "direction.bias",
)


class IntentModelError(SentimentModelError):
    """The intent head cannot be found or loaded, or does not fit the loaded student."""


@dataclass(frozen=True)
class Intent:
    """What an utterance asks of the robot.

    Attributes:
        intent: one of :data:`INTENTS`.
        advice: for a ``correction``, one of :data:`DIRECTIONS`; otherwise ``None``.
        confidence: the head's probability that ``intent`` (and, for a correction, ``advice``
            too) is right: ``p(intent)``, times ``p(advice | correction)`` for corrections.
            Not calibrated on held-out speech; 1.0 for a text with no words ("", "um").
    """

    intent: str
    advice: str | None
    confidence: float


SILENT = Intent(NO_INTENT, None, 1.0)
"""The intent of a text with no words after normalising: nothing was said."""


def student_fingerprint(student: StudentModel) -> str:
    """A sha256 of the student's sentiment-head weights (float32), naming which student an
    intent head was fitted on (the pooled embeddings change whenever the student does)."""
    digest = hashlib.sha256()
    for tensor in (student.weight, student.bias):
        digest.update(tensor.detach().float().contiguous().numpy().tobytes())
    return digest.hexdigest()


def pooled_embeddings(student: StudentModel, texts: Sequence[str]) -> Any:
    """The student's mean-pooled embeddings ``[n, 384]`` of already-normalised, non-empty
    ``texts``: the features of both its sentiment head and the intent head. Not locked."""
    return student.pool(student.preprocess(list(texts)))


class IntentHead:
    """The committed head: pooled embedding -> intent and direction probabilities."""

    def __init__(self, path: str | Path = INTENT_HEAD_PATH) -> None:
        from safetensors.torch import load_file

        file = Path(path)
        if not file.is_file():
            raise IntentModelError(
                f"intent head not found at {file}; train one with "
                "'python -m voicereward.language.training.intent'"
            )
        tensors = {k: v.float() for k, v in load_file(str(file)).items()}
        if set(tensors) != set(HEAD_TENSORS) or (
            tensors["intent.weight"].dim() != 3
            or tensors["intent.weight"].shape[1] != len(INTENTS)
            or tensors["direction.weight"].shape[1] != len(DIRECTIONS)
        ):
            raise IntentModelError(
                f"{file} is not an intent head (need tensors {', '.join(HEAD_TENSORS)} with "
                f"{len(INTENTS)} intents and {len(DIRECTIONS)} directions); retrain it with "
                "'python -m voicereward.language.training.intent'"
            )
        self.tensors = tensors
        self.path = file
        meta_path = file.with_suffix(".json")
        self.metadata: dict = (
            json.loads(meta_path.read_text(encoding="utf-8")) if meta_path.is_file() else {}
        )

    @property
    def dimension(self) -> int:
        """Size of the pooled embedding the head reads."""
        return int(self.tensors["mean"].shape[0])

    def probabilities(self, pooled: Any) -> tuple[Any, Any]:
        """``(p(intent) [n, 5], p(direction | correction) [n, 5])`` of pooled embeddings."""
        import torch

        t = self.tensors
        with torch.inference_mode():
            features = (pooled.float() - t["mean"]) / t["scale"]
            # [members, n, hidden]: every member reads the same standardised features.
            hidden = torch.nn.functional.gelu(
                torch.einsum("nd,mhd->mnh", features, t["hidden.weight"])
                + t["hidden.bias"][:, None]
            )
            intents = self._output(hidden, "intent").softmax(dim=-1).mean(0)
            directions = self._output(hidden, "direction").softmax(dim=-1).mean(0)
        return intents, directions

    def _output(self, hidden: Any, name: str) -> Any:
        import torch

        weight, bias = self.tensors[f"{name}.weight"], self.tensors[f"{name}.bias"]
        return torch.einsum("mnh,mch->mnc", hidden, weight) + bias[:, None]

    def intents(self, pooled: Any) -> list[Intent]:
        """One :class:`Intent` per row of pooled embeddings."""
        intents, directions = self.probabilities(pooled)
        found = []
        for p_intent, p_direction in zip(intents.tolist(), directions.tolist(), strict=True):
            best = max(range(len(INTENTS)), key=p_intent.__getitem__)
            if INTENTS[best] != CORRECTION:
                found.append(Intent(INTENTS[best], None, p_intent[best]))
                continue
            way = max(range(len(DIRECTIONS)), key=p_direction.__getitem__)
            found.append(Intent(CORRECTION, DIRECTIONS[way], p_intent[best] * p_direction[way]))
        return found


class IntentReader:
    """Reads the intent of texts, in one batch, with the default sentiment student's encoder.

    Args:
        student: the loaded student whose encoder to share; ``None`` -> the one
            :func:`voicereward.language.load.load_sentiment` shares (loaded on first use), so
            MiniLM is never loaded twice.
        head_path: the intent head's weights.

    Raises:
        IntentModelError: the head is missing, malformed, or was fitted on another student.
    """

    def __init__(
        self, student: StudentModel | None = None, head_path: str | Path = INTENT_HEAD_PATH
    ) -> None:
        if student is None:
            from voicereward.language.load import load_sentiment

            student = load_sentiment(STUDENT_MODEL)  # type: ignore[assignment]
        if not hasattr(student, "encoder") or not hasattr(student, "weight"):
            raise IntentModelError(
                f"the intent head reads the student's embeddings; {student!r} is not the "
                f"'{STUDENT_MODEL}' sentiment model"
            )
        self.student = student
        self.head = IntentHead(head_path)
        trained_on = self.head.metadata.get("student_fingerprint")
        if trained_on is not None and trained_on != student_fingerprint(student):
            raise IntentModelError(
                f"the intent head {self.head.path} was fitted on another sentiment student "
                "than the one loaded (its pooled embeddings differ); retrain it with "
                "'python -m voicereward.language.training.intent'"
            )
        if self.head.dimension != student.encoder.dimension:
            raise IntentModelError(
                f"the intent head reads {self.head.dimension} features but the student gives "
                f"{student.encoder.dimension}; retrain it"
            )
        # The student's own lock serialises its encoder; this one guards the reader's calls
        # when it is used without the student's score (the head itself is read-only).
        self._lock = getattr(student, "_lock", threading.Lock())

    def read(self, texts: Sequence[str]) -> list[Intent]:
        """The intent of each text (normalised first, so casing, punctuation and fillers do
        not matter); a text with no words gets :data:`SILENT`."""
        return self.score_and_read(texts)[1]

    def score_and_read(self, texts: Sequence[str]) -> tuple[list[float], list[Intent]]:
        """The student's sentiment scores and the intents of ``texts`` from one encoder pass.

        The scores equal ``student.score_batch(texts)`` (same normalisation, same network, same
        clipping to [-1, 1]; 0.0 for a text with no words)."""
        indexed = normalised_texts(texts)
        scores = [0.0] * len(texts)
        intents = [SILENT] * len(texts)
        if not indexed:
            return scores, intents
        student = self.student
        with self._lock:
            pooled = pooled_embeddings(student, [t for _, t in indexed])
            values = student.postprocess(student.head_logits(pooled))
        found = self.head.intents(pooled)
        for (i, _), value, intent in zip(indexed, values, found, strict=True):
            scores[i] = clip_score(value)
            intents[i] = intent
        return scores, intents

    def read_pooled(self, pooled: Any) -> list[Intent]:
        """Intents from pooled embeddings already computed (:func:`pooled_embeddings`)."""
        return self.head.intents(pooled)


def read_intents(texts: Sequence[str]) -> list[Intent]:
    """The intent of each text with the shared default reader (built on first use)."""
    return _default_reader().read(texts)


_DEFAULT: list[IntentReader] = []
_DEFAULT_LOCK = threading.Lock()


def _default_reader() -> IntentReader:
    with _DEFAULT_LOCK:
        if not _DEFAULT:
            _DEFAULT.append(IntentReader())
        return _DEFAULT[0]
