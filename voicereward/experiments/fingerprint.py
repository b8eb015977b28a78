"""Hashes of the code behind a result: the training code (stored with each run, for audit) and
the voice pipeline's code (stored with the clip cache, :mod:`~voicereward.experiments.clips`).

A fingerprint is computed from module *names*, resolved by the import system, so a module
that moved or was renamed fails loudly (:class:`RuntimeError`) instead of silently dropping
out of the hash. Neither fingerprint is part of a run key: keys hash configurations and data
(:func:`voicereward.experiments.grid.run_key`), so editing the code keeps stored runs usable,
and the stored fingerprint says which code produced them.
"""

from __future__ import annotations

import hashlib
import importlib.util
from collections.abc import Iterable
from pathlib import Path

TRAINING_MODULES = (
    "voicereward.rl.dqn",
    "voicereward.rl.td",
    "voicereward.rl.evaluation",
    "voicereward.rl.env",
    "voicereward.rl.images",
    "voicereward.rl.feedback",
    "voicereward.rl.ensemble",
    "voicereward.rl.fused_adadelta",
    "voicereward.rl.credit",
    "voicereward.rl.human",
    "voicereward.rl.feedback_replay",
    "voicereward.rl.q_learner",
    "voicereward.rl.tamer",
    "voicereward.rl.policy_shaping",
    "voicereward.rl.teaching",
    "voicereward.rl.advice",
)
"""Modules whose code decides a run's outcome (their hash is stored with each run): every
module of :mod:`voicereward.rl` that training imports (``tests/test_experiment_fingerprint.py``
checks that none is left out)."""

PIPELINE_MODULES = (
    "voicereward.reward.pipeline",
    "voicereward.reward.calibration",
    "voicereward.language.base",
    "voicereward.language.load",
    "voicereward.language.student",
    "voicereward.speech",
)
"""The voice pipeline's modules (their hash is stored with the clip cache)."""


def code_fingerprint(modules: Iterable[str]) -> str:
    """Hash of the source of ``modules`` (a package: every ``.py`` file below it), each file
    with its module name. A module that cannot be found raises: a fingerprint that silently
    left out a moved file would vouch for code it never read."""
    digest = hashlib.sha256()
    for name, path in sorted(module_files(modules)):
        digest.update(name.encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def module_files(modules: Iterable[str]) -> list[tuple[str, Path]]:
    """(module name, source file) of every file a fingerprint of ``modules`` reads.

    :raises RuntimeError: a module has no source file (not found, or not a ``.py`` file)
    """
    files = []
    for module in modules:
        try:
            spec = importlib.util.find_spec(module)
        except ModuleNotFoundError:  # its parent package is gone too
            spec = None
        if spec is None or spec.origin is None or not Path(spec.origin).is_file():
            raise RuntimeError(f"code fingerprint: module {module} not found (moved or renamed?)")
        if spec.submodule_search_locations:  # a package: all of it
            folder = Path(spec.origin).parent
            for path in sorted(folder.rglob("*.py")):
                relative = path.relative_to(folder).with_suffix("").parts
                parts = relative[:-1] if relative[-1] == "__init__" else relative
                files.append((".".join((module, *parts)), path))
        else:
            files.append((module, Path(spec.origin)))
    return files


def training_code_fingerprint() -> str:
    """Hash of the modules that train and evaluate a run (stored with each run)."""
    return code_fingerprint(TRAINING_MODULES)
