"""The package finds its data files through voicereward.resources, and the wheel carries them."""

import tomllib
from fnmatch import fnmatch
from pathlib import Path

from voicereward import corpora, resources
from voicereward.language import base as sentiment
from voicereward.language.training import head as sentiment_train
from voicereward.live import server

REPO = Path(__file__).resolve().parent.parent


def test_readers_use_the_resources_folders():
    assert corpora.DATASET_PATH.parent == resources.CORPORA_DIR
    assert sentiment_train.TEMPLATES_PATH.parent == resources.CORPORA_DIR
    assert sentiment.HEAD_PATH.parent == resources.DATA_DIR
    assert server.STATIC_DIR == resources.STATIC_DIR
    for folder in (resources.CORPORA_DIR, resources.DATA_DIR, resources.STATIC_DIR):
        assert folder.is_dir() and any(folder.iterdir()), folder


def test_in_a_checkout_the_corpora_are_the_top_level_folder():
    # one source: voicereward/_corpora links to corpora/, it holds no copy
    assert resources.CORPORA_DIR.resolve() == (REPO / "corpora").resolve()
    assert (REPO / "voicereward" / "_corpora").is_symlink()


def test_package_data_covers_every_shipped_file():
    config = tomllib.loads((REPO / "pyproject.toml").read_text())
    patterns = config["tool"]["setuptools"]["package-data"]["voicereward"]
    package = REPO / "voicereward"
    for folder in (resources.CORPORA_DIR, resources.DATA_DIR, resources.STATIC_DIR):
        relative = folder.relative_to(package)
        for file in folder.iterdir():
            name = f"{relative.as_posix()}/{file.name}"
            assert any(fnmatch(name, pattern) for pattern in patterns), f"{name} not packaged"
