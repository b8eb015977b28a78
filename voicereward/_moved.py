"""The module paths of voicereward 0.1, before the code moved into sub-packages.

``import voicereward.env`` or ``from voicereward.wrappers import VoiceFeedbackWrapper`` (the
paths the README and users' code have always used) keep working: each old path is an alias
of the module that now holds the code, the very same module object, so classes, ``isinstance``
checks, pickles and monkeypatching agree whichever name was used. The table below is the one
place that says where each old module went. New code imports the new paths.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import importlib.util
import sys

MOVED = {
    "audio": "speech.audio",
    "vad": "speech.vad",
    "enhance": "speech.enhance",
    "tts": "speech.tts",
    "asr": "speech.asr",
    "asr.base": "speech.asr.base",
    "asr.models": "speech.asr.models",
    "asr.snap": "speech.asr.snap",
    "asr.sphinx_engine": "speech.asr.sphinx_engine",
    "asr.text": "speech.asr.text",
    "asr.vosk_engine": "speech.asr.vosk_engine",
    "asr.whisper_engine": "speech.asr.whisper_engine",
    "sentiment": "language",
    "sentiment_student": "language.student",
    "sentiment_train": "language.training.head",
    "llm_sentiment": "language.llm",
    "llm_prompts": "language.llm_prompts",
    "example_retrieval": "language.example_retrieval",
    "bert_inference": "language.bert_inference",
    "fast_linear": "language.fast_linear",
    "utterances": "language.training.utterances",
    "calibration": "reward.calibration",
    "calibration_fit": "reward.calibration_fit",
    "evaluation": "reward.evaluation",
    "env": "rl.env",
    "images": "rl.images",
    "dqn": "rl.dqn",
    "ensemble": "rl.ensemble",
    "fused_adadelta": "rl.fused_adadelta",
    "feedback": "rl.feedback",
    "wrappers": "rl.wrappers",
    "experiment_store": "experiments.store",
    "experiment_report": "experiments.report",
    "experiment_sweep": "experiments.sweep",
    "experiment_feedback_errors": "experiments.feedback_errors",
    "children": "experiments.children",
    "live_feedback": "live.feedback_source",
}
"""Old module (under ``voicereward.``) -> the module that holds its code now. The old
``voicereward.reward``, ``voicereward.experiments`` and ``voicereward.cli`` are packages now,
whose ``__init__`` exports what the old modules' users imported."""


class _AliasLoader(importlib.abc.Loader):
    def __init__(self, target: str) -> None:
        self.target = target

    def create_module(self, spec: importlib.machinery.ModuleSpec):
        module = importlib.import_module(self.target)
        self.target_spec = module.__spec__
        return module

    def exec_module(self, module) -> None:
        # The module is already executed under its new name; the import system stores it
        # under the old name too, but sets its __spec__ to the alias's: put the real one back.
        module.__spec__ = self.target_spec


class _MovedFinder(importlib.abc.MetaPathFinder):
    """Finds ``voicereward.<old path>`` and answers with the module of its new path."""

    def find_spec(self, fullname: str, path=None, target=None):
        prefix, _, old = fullname.partition(".")
        if prefix != "voicereward":
            return None
        # an old module, or a module inside an old package ("asr.base" under "asr")
        head = old
        while head and head not in MOVED:
            head = head.rpartition(".")[0]
        if not head:
            return None
        new = f"voicereward.{MOVED[head]}{old[len(head) :]}"
        spec = importlib.util.find_spec(new)
        if spec is None:
            return None
        package = spec.submodule_search_locations is not None
        return importlib.machinery.ModuleSpec(fullname, _AliasLoader(new), is_package=package)


def install() -> None:
    """Add the finder once (``voicereward/__init__.py`` calls this)."""
    # First in line: the path finder would otherwise load a second copy of a module inside
    # an aliased package (voicereward.asr.base from voicereward.speech.asr's folder).
    if not any(isinstance(finder, _MovedFinder) for finder in sys.meta_path):
        sys.meta_path.insert(0, _MovedFinder())
