"""Shared pieces of the RL tests: a small rendered table task with its images, and phrases
with fixed scores standing in for a dataset and a sentiment model."""

from __future__ import annotations

from dataclasses import dataclass

from voicereward.rl.env import ImageConfig, TableTaskConfig, load_images
from voicereward.rl.images import TableImages


def rendered_task(
    train_per_class: int, test_per_class: int, nuisance: float
) -> tuple[TableTaskConfig, TableImages]:
    """A table task on a small bank of rendered images, and those images (rendered once: a
    later call with the same sizes gets the cached bank)."""
    images = ImageConfig(
        train_per_class=train_per_class, test_per_class=test_per_class, nuisance=nuisance
    )
    task = TableTaskConfig(images=images)
    return task, load_images(task.images)


@dataclass(frozen=True)
class FakePhrase:
    """What a trainer needs of a dataset phrase (:class:`voicereward.rl.feedback.PhraseLike`)."""

    text: str
    label: int


PHRASES = [FakePhrase("well done", 1), FakePhrase("fine", 1), FakePhrase("try again", -1)]
"""Two praises and one correction."""

SCORES = {"well done": 0.8, "fine": 0.6, "try again": -0.5}
"""A fake sentiment model's score of each of :data:`PHRASES`."""
