"""Surface-form invariance: a score never depends on how a text is written.

ASR engines capitalise and punctuate, people type in any case and insert "uh"; the sign of the
reward must not change with any of it. Checked on every evaluation list, for the default model
and for a backend with its own casing rules (VADER boosts "GREAT!!!").
"""

from __future__ import annotations

import re

import pytest

from voicereward.language import load_sentiment
from voicereward.language.training.student import evaluation_lists

# Written forms -> spoken-contraction swaps, both directions ("that is" <-> "that's").
_CONTRACT = {"that is": "that's", "it is": "it's", "do not": "don't", "you are": "you're"}
_EXPAND = {v: k for k, v in _CONTRACT.items()}


def _swap_contractions(text: str) -> str:
    for table in (_EXPAND, _CONTRACT):
        for a, b in table.items():
            swapped = re.sub(rf"\b{re.escape(a)}\b", b, text, flags=re.IGNORECASE)
            if swapped != text:
                return swapped
    return text


SURFACE_FORMS = {
    "as written": lambda t: t,
    "reference (lower case, bare)": lambda t: re.sub(r"[^\w' ]", "", t.lower()),
    "as the ASR writes it": lambda t: t[:1].upper() + t[1:] + ".",
    "shouted": lambda t: t.upper() + "!",
    "leading filler": lambda t: "Uh, " + t,
    "trailing filler and question": lambda t: t + ", um?",
    "contraction spelling": _swap_contractions,
}
ALL_TEXTS = sorted({t.text for texts in evaluation_lists().values() for t in texts})


def _violations(model) -> list[str]:
    forms = {name: [form(t) for t in ALL_TEXTS] for name, form in SURFACE_FORMS.items()}
    scores = {name: model.score_batch(texts) for name, texts in forms.items()}
    reference = scores["as written"]
    return [
        f"{forms[name][i]!r}: {value:+.3f} vs {reference[i]:+.3f}"
        for name, values in scores.items()
        for i, value in enumerate(values)
        if abs(value - reference[i]) > 1e-4
    ]


def test_the_lists_have_texts_whose_forms_differ():
    # The premise: the forms really differ as strings (else the test below proves nothing).
    assert len(ALL_TEXTS) > 400
    assert sum(_swap_contractions(t) != t for t in ALL_TEXTS) > 20


@pytest.mark.parametrize("backend", [None, "vader"])
def test_no_score_changes_with_surface_form(backend):
    assert _violations(load_sentiment(backend)) == []
