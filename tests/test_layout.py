"""The package's layout: the import graph of ``voicereward/`` has no circle, no import from a
lower layer to a higher one, no inference module importing training code, and no module
over the size limit. Every import is counted, also those inside functions (the circle this
layout removed ran through such lazy imports)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import voicereward

PACKAGE = Path(voicereward.__file__).parent

LAYERS = (
    ("errors", "text", "files", "plots", "lazy", "_moved"),
    ("resources",),
    ("corpora",),
    ("speech", "language"),  # peers: neither imports the other; reward joins them
    ("reward",),
    ("rl",),
    ("experiments", "live"),
    ("cli",),
)
"""Top-level rooms of the package, bottom to top: a module imports its own room or rooms of
lower layers only (the package's ``__init__`` sits below everything: it imports only
``_moved``)."""

TRAINING = "voicereward.language.training"
TRAINING_USERS = ("voicereward.language.training", "voicereward.cli")
"""Only these may import the training code: inference never loads the trainers."""

MAX_LINES = 700


def module_files(package: Path = PACKAGE) -> dict[str, Path]:
    """``{dotted module name: file}`` for every module of the package."""
    modules = {}
    for path in sorted(package.rglob("*.py")):
        parts = path.relative_to(package.parent).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        modules[".".join(parts)] = path
    return modules


def imports_of(name: str, path: Path, modules: dict[str, Path]) -> set[str]:
    """The package's modules that module ``name`` imports, anywhere in its body.

    ``from pkg import sub`` counts as an import of ``pkg.sub`` when that is a module (not of
    ``pkg``); a package's own ``__init__`` being run on the way is not counted."""
    is_package = path.name == "__init__.py"
    here = name if is_package else name.rpartition(".")[0]
    found: set[str] = set()

    def add(target: str) -> None:
        while target and target not in modules:
            target = target.rpartition(".")[0]
        if target and target != name:
            found.add(target)

    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] == "voicereward":
                    add(alias.name)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = here.split(".")[: len(here.split(".")) - node.level + 1]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            if module.split(".")[0] != "voicereward":
                continue
            for alias in node.names:
                if f"{module}.{alias.name}" in modules:
                    add(f"{module}.{alias.name}")
                else:
                    add(module)
    # an __init__ re-exporting its own sub-modules is the package's face, not a dependency
    return {t for t in found if not (is_package and t.startswith(name + "."))}


def import_graph(package: Path = PACKAGE) -> dict[str, set[str]]:
    modules = module_files(package)
    return {name: imports_of(name, path, modules) for name, path in modules.items()}


def room(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else None


def layer(module: str) -> int:
    name = room(module)
    if name is None:
        return -1
    for index, rooms in enumerate(LAYERS):
        if name in rooms:
            return index
    raise AssertionError(f"{module}: room {name!r} has no layer in LAYERS; add it there")


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Every strongly connected group of more than one module (Tarjan), as sorted lists."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for nxt in graph.get(node, ()):
            if nxt not in index:
                visit(nxt)
                low[node] = min(low[node], low[nxt])
            elif nxt in on_stack:
                low[node] = min(low[node], index[nxt])
        if low[node] == index[node]:
            group = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                group.append(member)
                if member == node:
                    break
            if len(group) > 1:
                found.append(sorted(group))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return found


@pytest.fixture(scope="module")
def graph():
    return import_graph()


def test_the_import_graph_has_no_circle(graph):
    assert cycles(graph) == []


def test_no_module_imports_a_higher_layer_or_a_peer_room(graph):
    bad = [
        f"{source} -> {target}"
        for source, targets in graph.items()
        for target in targets
        if room(target) != room(source) and layer(target) >= layer(source)
    ]
    assert bad == []


def test_inference_never_imports_training_code(graph):
    bad = [
        f"{source} -> {target}"
        for source, targets in graph.items()
        for target in targets
        if target.startswith(TRAINING) and not source.startswith(TRAINING_USERS)
    ]
    assert bad == []


def test_no_module_is_over_the_size_limit():
    sizes = {
        name: len(path.read_text(encoding="utf-8").splitlines())
        for name, path in module_files().items()
    }
    assert {name: n for name, n in sizes.items() if n > MAX_LINES} == {}


def test_the_checks_see_a_circle_an_upward_import_and_a_lazy_one(tmp_path):
    """The checker itself: a fake package with each fault is caught."""
    root = tmp_path / "voicereward"
    for folder in ("speech", "rl"):
        (root / folder).mkdir(parents=True)
        (root / folder / "__init__.py").write_text("")
    (root / "__init__.py").write_text("")
    (root / "speech" / "a.py").write_text("from voicereward.speech import b\n")
    (root / "speech" / "b.py").write_text("def f():\n    from voicereward.speech.a import x\n")
    (root / "speech" / "c.py").write_text("import voicereward.rl.env\n")
    (root / "rl" / "env.py").write_text("from voicereward.speech import c\n")
    fake = import_graph(root)
    assert fake["voicereward.speech.b"] == {"voicereward.speech.a"}  # the lazy import
    assert ["voicereward.speech.a", "voicereward.speech.b"] in cycles(fake)
    assert layer("voicereward.speech.c") < layer("voicereward.rl.env")
    assert "voicereward.rl.env" in fake["voicereward.speech.c"]


def test_the_old_module_paths_are_the_new_modules():
    """voicereward 0.1's import paths (README, examples, users' code) give the same module."""
    import importlib

    from voicereward import _moved

    for old, new in _moved.MOVED.items():
        alias = importlib.import_module(f"voicereward.{old}")
        assert alias is importlib.import_module(f"voicereward.{new}"), old
        assert alias.__spec__.name == f"voicereward.{new}"
    from voicereward.reward import VoiceFeedback, to_reward  # the documented entry point
    from voicereward.wrappers import VoiceFeedbackWrapper

    assert callable(to_reward) and VoiceFeedback.__module__ == "voicereward.reward.pipeline"
    assert VoiceFeedbackWrapper.__module__ == "voicereward.rl.wrappers"
    assert callable(importlib.import_module("voicereward.sentiment").load_sentiment)
