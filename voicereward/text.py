"""The project's one text normaliser: what a transcript or a phrase *says*, not how it is written.

Every comparison of texts (a transcript with its reference, a phrase with the dataset, a
training text with the evaluation lists) and every sentiment score goes through
:func:`normalize`, so that the answer never depends on surface form. It

- lower-cases and makes typographic apostrophes plain;
- reads hyphens as spaces and drops every other character that is not a letter (of any
  script), a digit, a space or an in-word apostrophe (so "." / "!" / "?" and commas vanish);
- expands contractions ("that's" -> "that is", "didn't" -> "did not", "can't" -> "can not",
  "you're" -> "you are"); a possessive "'s" after any other word loses its apostrophe;
- drops hesitation fillers ("uh", "um", "erm", "hmm", ...), as Whisper's English normaliser
  does, after joining the interjection "uh oh" / "uh-oh" into one word so that it keeps its
  meaning ("uh, oh no" is a filler and "oh no").

Repetitions ("no no no") and numbers are kept: they are what was said.
"""

from __future__ import annotations

import re

_APOSTROPHES = str.maketrans({"\u2019": "'", "\u2018": "'", "`": "'", "\u00b4": "'"})
# Letters of any script stay (the Korean Vosk model's phrases too); "_" is punctuation here.
_NOT_WORD = re.compile(r"[^\w' ]+|_")
_STRAY_APOSTROPHE = re.compile(r"(?<!\w)'|'(?!\w)")
# Hesitations carry no meaning; a leading "uh," must not change a score.
FILLERS = frozenset({"uh", "uhh", "um", "umm", "uhm", "er", "erm", "hmm", "hm", "mm", "mmm"})
_UH_OH = re.compile(r"\buh[\s-]*oh\b")
# Whole-word contractions whose expansion is not a plain suffix rule.
_IRREGULAR = {
    "can't": "can not",
    "cannot": "can not",
    "won't": "will not",
    "shan't": "shall not",
    "ain't": "is not",
    "let's": "let us",
    "i'm": "i am",
}
# "'s" reads "is" after these; elsewhere it is a possessive ("the robot's arm").
_IS_HOSTS = frozenset(
    "that it there here what where who how he she this everything nothing something".split()
)
_SUFFIXES = (("n't", " not"), ("'re", " are"), ("'ve", " have"), ("'ll", " will"), ("'d", " would"))


def _expand(word: str) -> str:
    if word in _IRREGULAR:
        return _IRREGULAR[word]
    for suffix, expansion in _SUFFIXES:
        if word.endswith(suffix) and len(word) > len(suffix):
            return word[: -len(suffix)] + expansion
    if word.endswith("'s") and word[:-2] in _IS_HOSTS:
        return word[:-2] + " is"
    return word.replace("'", "")


def normalize(text: str) -> str:
    """Lower-case words without punctuation, contractions or fillers.

    >>> normalize("Uh, that's NOT right!")
    'that is not right'
    >>> normalize("Don\u2019t do that.")
    'do not do that'
    """
    # "uh oh" is joined before punctuation goes, so "uh, oh no" keeps its filler reading.
    plain = _UH_OH.sub("uhoh", text.translate(_APOSTROPHES).lower()).replace("-", " ")
    plain = _STRAY_APOSTROPHE.sub(" ", _NOT_WORD.sub(" ", plain))
    words = " ".join(_expand(word) for word in plain.split()).split()
    return " ".join(word for word in words if word not in FILLERS)
