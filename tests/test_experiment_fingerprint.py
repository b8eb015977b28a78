"""Code fingerprints: computed from module names, over every file of a package, failing loudly
on a module that is gone (voicereward.experiments.fingerprint)."""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import pytest

import voicereward.speech
from voicereward.experiments.fingerprint import (
    PIPELINE_MODULES,
    TRAINING_MODULES,
    code_fingerprint,
    module_files,
    training_code_fingerprint,
)


@pytest.mark.parametrize(
    "module",
    [
        "voicereward.rl.no_such_module",  # its package is there
        "voicereward.no_such_package.dqn",  # its package is gone too
        "no_such_top_level_module_for_fingerprints",
    ],
)
def test_a_missing_module_raises(module):
    with pytest.raises(RuntimeError, match=f"module {module} not found"):
        code_fingerprint(["voicereward.rl.dqn", module])


def test_every_module_the_fingerprints_name_resolves():
    for names in (TRAINING_MODULES, PIPELINE_MODULES):
        files = module_files(names)
        assert {name for name, _ in files} >= set(names)
        assert all(path.is_file() and path.suffix == ".py" for _, path in files)
    assert len(training_code_fingerprint()) == 64
    assert len(code_fingerprint(PIPELINE_MODULES)) == 64


def test_the_training_fingerprint_reads_every_rl_module_training_imports():
    # code moved out of a training module into a new one must join TRAINING_MODULES
    seen, todo = set(), list(TRAINING_MODULES)
    while todo:
        module = todo.pop()
        seen.add(module)
        ((_, path),) = module_files([module])
        for node in ast.walk(ast.parse(path.read_text())):
            names = [node.module] if isinstance(node, ast.ImportFrom) and node.module else []
            names += [a.name for a in node.names] if isinstance(node, ast.Import) else []
            todo += [n for n in names if n.startswith("voicereward.rl.") and n not in seen]
    assert seen == set(TRAINING_MODULES)


def test_a_package_covers_every_python_file_below_it():
    folder = Path(voicereward.speech.__file__).parent
    files = module_files(["voicereward.speech"])
    assert sorted(path for _, path in files) == sorted(folder.rglob("*.py"))
    names = dict((path, name) for name, path in files)
    assert names[folder / "__init__.py"] == "voicereward.speech"
    assert names[folder / "asr" / "__init__.py"] == "voicereward.speech.asr"
    assert names[folder / "asr" / "base.py"] == "voicereward.speech.asr.base"


def _write(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    importlib.invalidate_caches()  # the import system caches folder listings


def test_the_hash_changes_with_any_file_of_the_modules_and_only_then(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(tmp_path))
    _write(tmp_path / "fingerprint_probe_module.py", "VALUE = 1\n")
    _write(tmp_path / "fingerprint_probe_package" / "__init__.py", "")
    _write(tmp_path / "fingerprint_probe_package" / "inner" / "deep.py", "X = 1\n")
    modules = ["fingerprint_probe_module", "fingerprint_probe_package"]
    first = code_fingerprint(modules)
    assert code_fingerprint(modules) == first
    assert code_fingerprint(reversed(modules)) == first  # files are hashed in a fixed order

    _write(tmp_path / "fingerprint_probe_module.py", "VALUE = 2\n")
    second = code_fingerprint(modules)
    assert second != first
    _write(tmp_path / "fingerprint_probe_package" / "inner" / "deep.py", "X = 2\n")
    third = code_fingerprint(modules)
    assert third != second  # a file deep in a package counts
    _write(tmp_path / "fingerprint_probe_package" / "new.py", "")
    assert code_fingerprint(modules) != third  # so does a new one
    assert (
        "fingerprint_probe_package.inner.deep",
        tmp_path / "fingerprint_probe_package" / "inner" / "deep.py",
    ) in module_files(modules)


def test_a_module_name_is_part_of_the_hash(tmp_path, monkeypatch):
    # the same source under another name is other code (a moved module is a change)
    monkeypatch.syspath_prepend(str(tmp_path))
    _write(tmp_path / "fingerprint_probe_a.py", "VALUE = 1\n")
    _write(tmp_path / "fingerprint_probe_b.py", "VALUE = 1\n")
    assert code_fingerprint(["fingerprint_probe_a"]) != code_fingerprint(["fingerprint_probe_b"])
