"""What the trainer wants: the intent of an utterance and, for corrections, its advice.

The vocabulary is fixed here, in one place, for the language model that reads intents and for
the learners that use the advice (:mod:`voicereward.rl.advice`).
"""

from __future__ import annotations

INTENTS: tuple[str, ...] = ("praise", "criticism", "correction", "hold", "none")
"""``praise``/``criticism``: an evaluation of what the robot just did; ``correction``: what
it should have done instead (a direction, :data:`DIRECTIONS`); ``hold``: stop moving, keep
still; ``none``: speech not meant as feedback."""

DIRECTIONS: tuple[str, ...] = ("raise", "lower", "other_way", "more", "less")
"""A correction's advice. ``raise``/``lower``: move the robot's end up/down; ``other_way``,
``more``, ``less``: relative to the robot's last action (the opposite direction, further the
same way, less far the same way)."""
