"""Every option that takes several values takes them repeated (``--snr clean --snr 10``),
comma-separated (``--snr clean,10``) or both, parsed by the one shared callback of
voicereward.cli.options; and ``synth --dataset`` reads a plain ``text,label`` file."""

from __future__ import annotations

import csv

import click
import pytest
from click.testing import CliRunner

from voicereward import corpora
from voicereward.cli import main
from voicereward.cli import options as opt

LIST_OPTIONS = [
    ("synth", "--voices", ["en-us", "en-gb+f3", "hibari:heart"], None),
    ("synth", "--snr", ["clean", "10", "-5", "2.5"], [None, 10.0, -5.0, 2.5]),
    ("eval", "--voices", ["en-us", "piper:joe"], None),
    ("eval", "--snr", ["clean", "10"], [None, 10.0]),
    ("sentiment train", "--signals", ["lexicon", "frames", "negation"], None),
    ("experiment", "--optimizers", ["sgd", "adadelta"], None),
    ("experiment", "--feedback", ["none", "prdc"], None),
    ("experiment", "--learning-rate", ["adadelta=1.0", "0.01"], {"adadelta": 1.0, "*": 0.01}),
    ("experiment sweep", "--levels", ["0", "0.05", "1.0"], [0.0, 0.05, 1.0]),
    ("experiment sweep", "--optimizers", ["adam", "sgd", "adagrad"], None),
    ("experiment sweep", "--learning-rate", ["sgd=0.1", "adam=0.001"], {"sgd": 0.1, "adam": 0.001}),
    ("experiment feedback-errors", "--optimizers", ["sgd"], None),
    ("experiment teach", "--optimizers", ["adam", "adagrad"], None),
]
"""(command, option, items, parsed value; None: the items themselves)."""

REQUIRED = {"synth": ["--out", "out"]}
"""Options a command cannot parse without."""


def _command(path: str) -> click.Command:
    command = main
    for name in path.split():
        command = command.commands[name]
    return command


def _parse(path: str, args: list[str]) -> dict:
    """The values click hands the command for ``args`` (nothing runs)."""
    command = _command(path)
    with command.make_context(path.split()[-1], [*REQUIRED.get(path, []), *args]) as ctx:
        return ctx.params


def _param(path: str, option: str) -> click.Option:
    return next(p for p in _command(path).params if option in p.opts)


def _all_options(command: click.Command, path: str = ""):
    for param in command.params:
        yield path, param
    for name, sub in getattr(command, "commands", {}).items():
        yield from _all_options(sub, f"{path} {name}".strip())


def test_every_multi_value_option_is_listed_here_and_parsed_by_the_shared_callback():
    multi = {(path, p.opts[0]) for path, p in _all_options(main) if getattr(p, "multiple", False)}
    assert multi == {(path, option) for path, option, _, _ in LIST_OPTIONS}
    for path, option in multi:
        callback = _param(path, option).callback
        assert callback is not None and callback.__qualname__ == "list_callback.<locals>.parse"


@pytest.mark.parametrize(
    "path, option, items, parsed", LIST_OPTIONS, ids=lambda v: v if isinstance(v, str) else ""
)
def test_comma_separated_and_repeated_values_parse_the_same(path, option, items, parsed):
    name = _param(path, option).name
    expected = items if parsed is None else parsed
    comma = _parse(path, [option, ",".join(items)])[name]
    spaced = _parse(path, [option, " , ".join(items) + ","])[name]
    repeated = _parse(path, [arg for item in items for arg in (option, item)])[name]
    mixed = _parse(path, [option, ",".join(items[:1]), option, ",".join(items[1:])])[name]
    assert comma == spaced == repeated == mixed == expected


@pytest.mark.parametrize(
    "path, option, default",
    [
        ("synth", "--snr", [None]),
        ("eval", "--snr", [None, 10.0]),
        ("eval", "--voices", None),
        ("experiment", "--optimizers", None),
        ("experiment", "--learning-rate", None),
        ("experiment sweep", "--levels", [0.0, 0.05, 0.1, 0.2, 0.3, 0.5, 1.0]),
        ("experiment feedback-errors", "--optimizers", ["adam", "sgd"]),
        ("experiment teach", "--optimizers", ["sgd", "adam", "adagrad"]),
    ],
)
def test_the_defaults_parse_as_before(path, option, default):
    assert _parse(path, [])[_param(path, option).name] == default


@pytest.mark.parametrize(
    "path, option, value",
    [
        ("experiment", "--optimizers", "sgd,rmsprop"),
        ("experiment", "--feedback", "none,always"),
        ("experiment", "--learning-rate", "adam=0"),
        ("experiment sweep", "--levels", "0,x"),
        ("eval", "--snr", "clean,loud"),
    ],
)
def test_a_bad_item_is_a_usage_error_naming_the_option(path, option, value):
    result = CliRunner().invoke(main, [*path.split(), *REQUIRED.get(path, []), option, value])
    assert result.exit_code == 2 and f"'{option}'" in result.output


def test_the_list_parser_on_its_own():
    assert opt.split_items(None) == [] and opt.split_items("") == []
    assert opt.split_items(" a, b ,,c ") == ["a", "b", "c"]
    assert opt.split_items(("a,b", "c", " ", "d,")) == ["a", "b", "c", "d"]


try:
    from hypothesis import given
    from hypothesis import strategies as st
except ImportError:  # the dev extra has it
    given = None

if given is not None:
    ITEM = (
        st.text(st.characters(blacklist_characters=",", blacklist_categories=("Cs",)), min_size=1)
        .map(str.strip)
        .filter(bool)
    )

    @given(st.lists(ITEM, max_size=8), st.data())
    def test_any_grouping_of_items_into_repeated_values_gives_the_same_list(items, data):
        cuts = sorted(data.draw(st.lists(st.integers(0, len(items)), max_size=4)))
        bounds = [0, *cuts, len(items)]
        separator = data.draw(st.sampled_from([",", ", ", " ,", " , "]))
        values = [separator.join(items[a:b]) for a, b in zip(bounds, bounds[1:], strict=False)]
        assert opt.split_items(values) == items
        assert opt.split_items(",".join(items)) == items

    @given(st.lists(st.sampled_from(opt.OPTIMIZERS), min_size=1, max_size=6))
    def test_the_optimizers_parse_the_same_either_way(optimizers):
        comma = _parse("experiment", ["--optimizers", ",".join(optimizers)])["optimizers"]
        repeated = [arg for name in optimizers for arg in ("--optimizers", name)]
        assert comma == _parse("experiment", repeated)["optimizers"] == optimizers


# --- synth --dataset: the dataset's columns, or just text,label ----------------------------


def test_a_text_label_file_reads_with_the_datasets_labels(tmp_path):
    path = tmp_path / "phrases.csv"
    path.write_text(
        "\ufefftext,label,note\nWell done,positive,x\nToo slow,NEGATIVE,\nGreat, +1 ,\nBad,-1,\n",
        encoding="utf-8",
    )
    assert corpora.load_labelled_texts(path) == [
        ("Well done", 1),
        ("Too slow", -1),
        ("Great", 1),
        ("Bad", -1),
    ]
    dataset = corpora.load_labelled_texts(None)
    assert dataset == [(p.text, p.label) for p in corpora.load_dataset()]


@pytest.mark.parametrize(
    "content, expected",
    [
        ("text,label\nWell done,good\n", "line 2"),
        ("text,label\n,1\n", "line 2"),
        ("text,score\nWell done,1\n", "text,label"),
        ("text,label\n", "no phrases"),
    ],
)
def test_a_bad_text_label_file_is_a_one_line_error_before_anything_is_written(
    tmp_path, content, expected
):
    path = tmp_path / "phrases.csv"
    path.write_text(content, encoding="utf-8")
    out = tmp_path / "set"
    result = CliRunner().invoke(main, ["synth", "--out", str(out), "--dataset", str(path)])
    assert result.exit_code == 2, result.output
    [error] = [line for line in result.output.splitlines() if line.startswith("error")]
    assert str(path) in error and expected in error
    assert not out.exists()


def test_synth_speaks_a_text_label_file(tmp_path):
    path = tmp_path / "phrases.csv"
    path.write_text("text,label\nWell done,positive\nTry again,-1\n", encoding="utf-8")
    out = tmp_path / "set"
    args = ["synth", "--out", str(out), "--voices", "en-us", "--snr", "clean", "--snr", "10"]
    result = CliRunner().invoke(main, [*args, "--dataset", str(path)])
    assert result.exit_code == 0, result.output
    with open(out / "manifest.csv", newline="", encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    assert [(r["text"], r["label"], r["condition"]) for r in rows] == [
        ("Well done", "1", "clean"),
        ("Well done", "1", "snr10"),
        ("Try again", "-1", "clean"),
        ("Try again", "-1", "snr10"),
    ]
    assert all((out / r["path"]).stat().st_size > 0 for r in rows)
