"""The labelled examples nearest a text, for prompts chosen per text (the ``llm`` backend).

A small language model reads feedback better when the examples before it resemble it (Liu et
al. 2022, "What makes good in-context examples for GPT-3?"). Measured with Gemma 3 270M, one
many-shot prompt with the four nearest generated examples put after it against the committed
three prompts: 51 against 91 errors of 852 on the development lists dev..dev5, but only 19
against 22 of 211 on the later list dev6, and slower; so it is an option of
:func:`voicereward.language.llm_prompts.build`, not the default (README). Nearness here is word
overlap, the cosine of the sets of words and word pairs of the normalised texts
(:func:`voicereward.text.normalize`, so casing, punctuation and fillers do not change which
examples are chosen): no second model to load, a few milliseconds a text.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Sequence

from voicereward.text import normalize


def features(text: str) -> frozenset[str]:
    """The words and adjacent word pairs of the normalised text."""
    words = normalize(text).split()
    return frozenset(words + [f"{a} {b}" for a, b in zip(words, words[1:], strict=False)])


class ExampleRetriever:
    """The ``k`` labelled examples nearest a text: the most shared words and word pairs, for
    their number (the cosine of the two feature sets).

    Args:
        examples: ``(text, label word)`` pairs to choose from.
        k: how many to return.

    An example whose normalised text is the text itself is never chosen, so that texts taken
    from ``examples`` (as when the prompts' label offsets are fitted) see what new texts see.
    Ties are broken by the example's text, so the choice is deterministic.
    """

    def __init__(self, examples: Sequence[tuple[str, str]], k: int) -> None:
        if k < 1:
            raise ValueError(f"k must be at least 1, got {k}")
        self.examples = tuple((str(text), str(label)) for text, label in examples)
        self.k = k
        self._features = [features(text) for text, _ in self.examples]
        self._normalised = [normalize(text) for text, _ in self.examples]
        self._index: dict[str, list[int]] = defaultdict(list)
        for i, found in enumerate(self._features):
            for feature in found:
                self._index[feature].append(i)

    def nearest(self, text: str) -> list[tuple[str, str]]:
        """Up to ``k`` examples, the nearest last (next to the text in a prompt)."""
        query = features(text)
        own = normalize(text)
        shared: dict[int, int] = defaultdict(int)
        for feature in query:
            for i in self._index.get(feature, ()):
                shared[i] += 1
        ranked = sorted(
            (
                (-count / math.sqrt(len(query) * len(self._features[i])), self.examples[i][0], i)
                for i, count in shared.items()
                if self._normalised[i] != own
            )
        )
        return [self.examples[i] for _, _, i in ranked[: self.k]][::-1]
