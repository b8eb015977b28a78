"""What several commands share, each defined once: options, their parsing, error handling.

- behaviour of every command: the error boundary :func:`friendly_errors` (in
  :mod:`voicereward.cli.errors`: a :class:`UserError` exits 2, an ``OSError`` or a full disk
  1, each as one line), :func:`echo_json` (always valid JSON);
- the checked values, in :mod:`voicereward.cli.values`: :func:`finite_float` (every float
  option: no NaN, no infinity), :func:`count` (every count: an upper bound),
  :class:`OutputFolder` and :class:`OutputFile` (an output path that cannot be written fails
  while parsing, before any model loads), :data:`SEED`. Both modules' names are re-exported
  here, so that a command reaches everything as ``opt.X``;
- option decorators: one option, or a fixed run of options in help order (click lists options
  in the order a command's decorators stand, top to bottom). Where commands word an option's
  help differently, a factory takes the help text: the name, type and default stay one
  definition and every ``--help`` reads as before (:func:`file_option` and
  :func:`folder_option` for every path option that names a file or a folder);
- the speech options: :func:`speech_options` hands the engine flags to a command as one
  :class:`Speech`, parsed into the library's engine options where the command asks; the gate;
- every option that takes several values (voices, SNRs, optimizers, feedback schedules,
  nuisance levels, signals, learning rates) is a :func:`list_option`: given repeated, comma-
  separated or both, parsed by the one :func:`list_callback`.

An option used by one command only stays with that command. Nothing here imports torch or a
model: ``voicereward --help`` must stay instant.
"""

from __future__ import annotations

import dataclasses
import errno
import functools
import json
import math
import os
import socket
from collections.abc import Callable, Iterable
from pathlib import Path

import click

from voicereward.cli import quiet
from voicereward.cli.errors import (  # noqa: F401 (re-exported: the commands' opt.X)
    EXIT_BAD_INPUT,
    EXIT_ENVIRONMENT,
    environment_error,
    friendly_errors,
)
from voicereward.cli.values import (  # noqa: F401 (re-exported: the commands' opt.X)
    FINITE_FLOAT,
    MAX_EPISODES,
    MAX_IMAGES,
    MAX_RUNS,
    MAX_WAIT_SECONDS,
    SEED,
    Count,
    FiniteFloat,
    FiniteFloatRange,
    OutputFile,
    OutputFolder,
    SeedType,
    count,
    finite_float,
    output_folder_problem,
)
from voicereward.errors import UserError

OPTIMIZERS = ("sgd", "adam", "adagrad", "adadelta")
FEEDBACK_SCHEDULES = ("none", "consec", "prdc")
TRAINERS = ("voice", "text", "oracle")

# --- every command ------------------------------------------------------------------------


def json_ready(value):
    """``value`` with every float that is not finite (NaN, infinities; numpy's too) as None
    (JSON's null): what :func:`echo_json` prints is always valid JSON."""
    if isinstance(value, float) or type(value).__name__ in ("float32", "float64", "float16"):
        number = float(value)
        return number if math.isfinite(number) else None
    if isinstance(value, dict):
        return {key: json_ready(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(item) for item in value]
    return value


def echo_json(value, indent: int | None = None) -> None:
    """Print ``value`` as JSON: one line, or indented for a reader. Never ``NaN`` or
    ``Infinity`` (not JSON): such a number prints as null (:func:`json_ready`)."""
    click.echo(json.dumps(json_ready(value), indent=indent, allow_nan=False))


def choice_option(*names: str, choices: tuple[str, ...], default: str, help: str):
    """An option taking one of ``choices``, its default shown in the help."""
    return click.option(
        *names, type=click.Choice(list(choices)), default=default, show_default=True, help=help
    )


def range_option(*names: str, low: float, high: float, default: float, help: str):
    """A number in [``low``, ``high``] (NaN refused), its default shown."""
    return click.option(
        *names, type=finite_float(low, high), default=default, show_default=True, help=help
    )


def option_group(*decorators):
    """One decorator that applies ``decorators`` as if written in this order above a command."""

    def decorate(func):
        for decorator in reversed(decorators):
            func = decorator(func)
        return func

    return decorate


def _json_run(ctx, _param, value: bool) -> bool:
    if value:
        quiet.json_run(ctx)
    return value


def json_option(help: str):
    """``--json``: the command prints JSON instead of text (what JSON, ``help`` says); no
    third-party progress bar shares its output (:func:`voicereward.cli.quiet.json_run`)."""
    return click.option("--json", "as_json", is_flag=True, callback=_json_run, help=help)


def file_option(*names: str, help: str, output: bool = False):
    """An optional path that must not be a folder: a file to read, or to write (``output``:
    an :class:`OutputFile`, checked while parsing)."""
    file = OutputFile() if output else click.Path(dir_okay=False)
    return click.option(*names, type=file, default=None, help=help)


def folder_option(
    *names: str,
    help: str,
    default: str | None = None,
    required: bool = False,
    output: bool = False,
):
    """A path that must not be a file: a folder to read or write (``output``: an
    :class:`OutputFolder`, checked while parsing); a ``default`` is shown. A ``required``
    one takes no default (click would take an explicit None as given)."""
    folder = OutputFolder() if output else click.Path(file_okay=False)
    if required:
        return click.option(*names, type=folder, required=True, help=help)
    return click.option(
        *names, type=folder, default=default, show_default=default is not None, help=help
    )


def seed_option(help: str, default: int | None = 0):
    """``--seed``, checked by :data:`SEED`; ``default=None`` leaves the choice to the library."""
    return click.option(
        "--seed", type=SEED, default=default, show_default=default is not None, help=help
    )


def split_items(values: str | Iterable[str] | None) -> list[str]:
    """The items of a multi-value option, however given: repeated (``--snr clean --snr 10``),
    comma-separated (``--snr clean,10``) or both. Blanks around items and empty items (a
    trailing comma) are dropped."""
    if values is None:
        return []
    if isinstance(values, str):
        values = [values]
    return [item.strip() for value in values for item in value.split(",") if item.strip()]


def list_callback(
    convert: Callable[[str], object] = str,
    choices: tuple[str, ...] | None = None,
    collect: Callable = list,
):
    """The click callback of every multi-value option: :func:`split_items`, each item checked
    against ``choices`` and turned into a value by ``convert`` (which raises ``ValueError``
    with the message to show), and the values ``collect``-ed (a list; ``dict`` for pairs).
    Nothing given is None: the command's or the library's default."""

    def parse(_ctx, _param, value):
        items = split_items(value)
        if not items:
            return None
        if choices is not None:
            unknown = [item for item in items if item not in choices]
            if unknown:
                raise click.BadParameter(f"unknown {', '.join(unknown)}; use some of {choices}")
        try:
            return collect(convert(item) for item in items)
        except ValueError as exc:
            raise click.BadParameter(str(exc)) from None

    return parse


def list_option(
    *names: str,
    help: str,
    default: str | tuple[str, ...] | None = None,
    show_default: bool = False,
    convert: Callable[[str], object] = str,
    choices: tuple[str, ...] | None = None,
    collect: Callable = list,
):
    """An option that takes several values, repeated or comma-separated (:func:`list_callback`).
    A ``default`` is written as the user would give it (``"adam,sgd"``), and shown so."""
    if isinstance(default, str):
        default = (default,)
    return click.option(
        *names,
        multiple=True,
        default=default,
        show_default=show_default,
        callback=list_callback(convert, choices, collect),
        help=help,
    )


def snr_db(item: str) -> float | None:
    """One noise condition: ``clean`` (None) or a finite SNR in dB."""
    if item == "clean":
        return None
    try:
        value = float(item)
    except ValueError:
        value = math.nan
    if not math.isfinite(value):
        raise ValueError(f"takes 'clean' or numbers in dB, got {item!r}")
    return value


def voices_option(help: str):
    """``--voices``: synthesized voices, checked by the command before anything loads
    (:func:`voicereward.speech.tts.check_voices`)."""
    return list_option("--voices", help=help)


def snr_option(default: tuple[str, ...], help: str, dest: str = "snrs"):
    """``--snr``: noise conditions, ``clean`` or SNRs in dB, as ``float | None``."""
    return list_option("--snr", dest, default=default, show_default=True, convert=snr_db, help=help)


def probability_or(value: str, word: str, option: str = "--min-confidence") -> float | str:
    """A probability in 0-1, or the one ``word`` the option also takes."""
    if value.strip().lower() == word:
        return word
    try:
        number = float(value)
    except ValueError:
        number = -1.0
    if not 0.0 <= number <= 1.0:
        raise click.BadParameter(
            f"takes a probability in 0-1 or '{word}', got {value!r}", param_hint=option
        )
    return number


# --- speech: which engine and models, the confidence gate ---------------------------------

EXIT_CODES = (
    "Exit status: 0 when every FILE was read (one without speech or feedback included); 1 "
    "when some FILE is not usable audio (empty, corrupt, not audio); 2 when some FILE is "
    "missing or not a file, or the options are wrong. The other files are printed either way."
)
"""The epilog of the commands that read audio FILES."""


def not_a_file(path: str) -> bool:
    """Say on stderr why ``path`` cannot be an input file; False when it can."""
    if Path(path).is_file():
        return False
    what = "is not a file" if Path(path).exists() else "not found"
    click.echo(f"error: {path}: {what}", err=True)
    return True


asr_option = click.option(
    "--asr",
    "--engine",
    "asr_engine",
    default="whisper",
    show_default=True,
    type=click.Choice(["whisper", "vosk", "pocketsphinx"]),
    help="ASR engine.",
)
snap_option = click.option(
    "--snap-vocabulary",
    type=finite_float(0.0, 1.0),
    default=None,
    help="Closed vocabulary (whisper only): a transcript that is not a dataset phrase becomes "
    "the phrase that sounds nearest, when within this phoneme distance (0-1, e.g. 0.3). Off "
    "by default: it also pulls other speech onto the phrases.",
)
model_options = option_group(
    click.option(
        "--model", default=None, help="Whisper model name/folder (tiny.en, base), or Vosk folder."
    ),
    click.option(
        "--lang", default=None, help="Spoken language: whisper language code, or Vosk language."
    ),
    click.option(
        "--vocabulary",
        default=None,
        help="'dataset' (the 100 phrases; whisper's default), 'none', or a text file with one "
        "phrase per line (a grammar for vosk and pocketsphinx).",
    ),
)
"""``--model``, ``--lang`` and ``--vocabulary``: what the engine loads and expects."""

sentiment_option = click.option(
    "--sentiment-model",
    default=None,
    help="Sentiment model: student (default, embedded), minilm (the earlier head), llm (Gemma 3 "
    "270M read few-shot, needs the llm extra; llm:smollm2-135m for SmolLM2), vader, or a "
    "Hugging Face sequence-classification checkpoint path or hub id.",
)
gate_option = click.option(
    "--min-confidence",
    default=None,
    metavar="P|none",
    help="Give no feedback when the calibrated probability that the reward's sign is right is "
    "below P (0-1); 'none' always answers. Default: the library's calibrated default.",
)


def engine_options(
    asr_engine: str,
    snap_vocabulary: float | None = None,
    model: str | None = None,
    lang: str | None = None,
    vocabulary: str | None = None,
) -> dict:
    """The engine options the shared command-line flags ask for (same for every command)."""
    options: dict = {}
    if snap_vocabulary is not None:
        if asr_engine != "whisper":
            raise click.BadParameter(
                "only the whisper engine snaps", param_hint="--snap-vocabulary"
            )
        options["snap_vocabulary"] = snap_vocabulary
    if model is not None:
        if asr_engine == "pocketsphinx":
            raise click.BadParameter("pocketsphinx has one built-in model", param_hint="--model")
        options["model"] = model
    if lang is not None:
        if asr_engine == "pocketsphinx":
            raise click.BadParameter("pocketsphinx speaks en-us only", param_hint="--lang")
        options["language" if asr_engine == "whisper" else "lang"] = lang
    if vocabulary == "dataset":
        options["vocabulary"] = "dataset"
    elif vocabulary == "none":
        options["vocabulary"] = None
    elif vocabulary is not None:
        if not Path(vocabulary).is_file():
            raise UserError(f"--vocabulary: no such file {vocabulary}")
        lines = Path(vocabulary).read_text(encoding="utf-8").splitlines()
        options["vocabulary"] = [line.strip() for line in lines if line.strip()]
    return options


@dataclasses.dataclass(frozen=True)
class Speech:
    """The flags of :func:`speech_options` as given. :meth:`engine_options` checks them where
    the command calls it, so that a command's errors come in the order they always did."""

    asr_engine: str
    model: str | None
    lang: str | None
    vocabulary: str | None
    snap_vocabulary: float | None

    def engine_options(self) -> dict:
        """The library's engine options (:func:`engine_options`)."""
        return engine_options(
            self.asr_engine, self.snap_vocabulary, self.model, self.lang, self.vocabulary
        )


def speech_options(command):
    """``--asr``, ``--model``, ``--lang``, ``--vocabulary`` and ``--snap-vocabulary`` in this
    order, handed to ``command`` as one keyword argument ``speech``, a :class:`Speech`."""

    @functools.wraps(command)
    def wrapper(*args, asr_engine, model, lang, vocabulary, snap_vocabulary, **kwargs):
        speech = Speech(asr_engine, model, lang, vocabulary, snap_vocabulary)
        return command(*args, speech=speech, **kwargs)

    return option_group(asr_option, model_options, snap_option)(wrapper)


def gate(min_confidence: str | None) -> dict:
    """VoiceFeedback's gate options for ``--min-confidence`` (nothing given: its default)."""
    if min_confidence is None:
        return {}
    value = probability_or(min_confidence, "none")
    return {"min_confidence": None if value == "none" else value}


# --- the table task and the DQN -------------------------------------------------------------


def optimizer_option(default: str | None, help: str):
    """``--optimizer``: one of :data:`OPTIMIZERS`."""
    return click.option(
        "--optimizer",
        type=click.Choice(list(OPTIMIZERS)),
        default=default,
        show_default=default is not None,
        help=help,
    )


def trainer_option(help: str):
    """``--trainer``: who gives the feedback, one of :data:`TRAINERS`."""
    return click.option(
        "--trainer",
        type=click.Choice(list(TRAINERS)),
        default="voice",
        show_default=True,
        help=help,
    )


def image_folder_option(help: str):
    """``--images FOLDER``: real table images, one sub-folder per state."""
    return click.option(
        "--images",
        "image_folder",
        type=click.Path(exists=True, file_okay=False),
        default=None,
        help=help,
    )


def nuisance_option(help: str):
    """``--nuisance``: how much the rendered images vary; none given, the library's level."""
    return click.option("--nuisance", type=finite_float(0.0, 1.0), default=None, help=help)


image_count_options = option_group(
    click.option(
        "--train-images",
        type=count(1, MAX_IMAGES),
        default=200,
        show_default=True,
        help="Rendered training images per state.",
    ),
    click.option(
        "--test-images",
        type=count(1, MAX_IMAGES),
        default=100,
        show_default=True,
        help="Rendered held-out images per state.",
    ),
)
threshold_option = click.option(
    "--threshold",
    type=finite_float(0.0, 1.0, min_open=True),
    default=0.95,
    show_default=True,
    help="Convergence: the share of every state's images that must get the optimal action.",
)
task_options = option_group(
    nuisance_option(
        "Nuisance variation of the rendered images, 0 (one clean view per state) to 1 "
        "(heavy) [default: 0.5]."
    ),
    image_count_options,
    threshold_option,
)
"""The rendered task of the experiment commands: nuisance, image counts, convergence."""


# --- the experiment commands' grids ---------------------------------------------------------


def runs_option(default: int = 30, help: str = "Runs (seeds) per setting."):
    """``--runs``: seeds per cell of an experiment's grid."""
    return click.option(
        "--runs", type=count(1, MAX_RUNS), default=default, show_default=True, help=help
    )


episodes_option = click.option(
    "--episodes",
    type=count(1, MAX_EPISODES),
    default=20_000,
    show_default=True,
    help="Episodes per run.",
)


def optimizers_option(default: str | None = None):
    """``--optimizers``, some of :data:`OPTIMIZERS`; no ``default``: all of them."""
    if default is None:
        return list_option(
            "--optimizers",
            choices=OPTIMIZERS,
            help="Comma-separated or repeated optimizers [default: sgd,adam,adagrad,adadelta].",
        )
    return list_option(
        "--optimizers",
        default=default,
        show_default=True,
        choices=OPTIMIZERS,
        help="Comma-separated or repeated optimizers.",
    )


def learning_rate(item: str) -> tuple[str, float]:
    """One item of ``--learning-rate``: ``RATE`` (``"*"``, every optimizer) or ``OPT=RATE``;
    the items collected as a dict (``"1.0"`` -> every optimizer; ``"adadelta=1.0,sgd=0.01"``
    -> those two)."""
    name, _, number = item.rpartition("=")
    name = name.strip() or "*"
    if name != "*" and name not in OPTIMIZERS:
        raise ValueError(f"unknown optimizer {name!r}; use some of {OPTIMIZERS}")
    try:
        rate = float(number)
    except ValueError:
        raise ValueError(f"{number!r} is not a number") from None
    if not (math.isfinite(rate) and rate > 0):
        raise ValueError(f"a learning rate is positive and finite, not {number}")
    return name, rate


learning_rate_option = list_option(
    "--learning-rate",
    "learning_rates",
    convert=learning_rate,
    collect=dict,
    help="The optimizers' learning rate: RATE for all, or OPT=RATE per optimizer, "
    "comma-separated or repeated (e.g. adadelta=1.0: Zeiler's Adadelta has no rate; torch's "
    "lr scales his update) [default: Table 3's 0.001 for every optimizer].",
)


def eval_split_option(help: str):
    """``--eval-split``: the images the convergence verdict is judged on."""
    return click.option(
        "--eval-split",
        type=click.Choice(["test", "train"]),
        default="test",
        show_default=True,
        help=help,
    )


RESUMABLE = "Report folder; its runs.sqlite stores every finished run (rerun to resume)."


def report_folder_option(default: str, help: str = RESUMABLE, output: bool = True):
    """``--out``: the report folder of an experiment command, checked while parsing
    (``output=False``: by the command, with :func:`check_output_folder`; a group's default
    must not be checked when a sub-command runs)."""
    return folder_option("--out", default=default, help=help, output=output)


def check_output_folder(path: str | os.PathLike, option: str = "--out") -> None:
    """:func:`output_folder_problem` as click's error of ``option``, for a command to call
    before it loads or trains anything."""
    problem = output_folder_problem(path)
    if problem is not None:
        raise click.BadParameter(problem, param_hint=f"'{option}'")


backend_options = option_group(
    choice_option(
        "--backend",
        choices=("local", "ray"),
        default="local",
        help="local: a process pool on this machine; ray: a Ray cluster (pip install "
        "'voicereward[ray]').",
    ),
    click.option(
        "--address",
        default=None,
        help="Ray cluster address HOST:PORT [default: start Ray locally].",
    ),
)
"""``--backend`` and ``--address``: where an experiment's runs are trained."""

report_only_option = click.option(
    "--report-only", is_flag=True, help="Rebuild the report from the stored runs; train nothing."
)
parallel_options = option_group(
    click.option(
        "--workers",
        default=None,
        type=click.IntRange(1, 4096),
        help="Local processes, each using cores/workers torch threads; 1 trains in this process "
        "[default: one per two cores].",
    ),
    # experiments.DEFAULT_BATCH_SIZE (not imported: that module loads torch, the CLI starts
    # without)
    click.option(
        "--batch-size",
        default=None,
        type=click.IntRange(1, 1_000_000),
        help="At most this many runs of one optimizer trained together as one batched ensemble "
        "[default: 150, so each optimizer's runs of the paper's grid or the sweep train "
        "together].",
    ),
)
"""``--workers`` and ``--batch-size``: how the runs of a grid spread over the machine."""


# --- local web pages (live, record) -------------------------------------------------------

server_options = option_group(
    click.option(
        "--host",
        default="127.0.0.1",
        show_default=True,
        help="Address to serve on; anything but loopback serves others on the network, who "
        "then need the random token of the printed address.",
    ),
    click.option(
        "--port",
        type=click.IntRange(1, 65535),
        default=8000,
        show_default=True,
        help="Port to serve on.",
    ),
)
"""``--host`` and ``--port`` of a command that serves a page."""


def check_port(host: str, port: int) -> None:
    """Refuse a ``host``/``port`` the server could not listen on (in use, not this machine's
    address, a privileged port): bind it as uvicorn will, then let it go.

    :raises UserError: saying why, in one line.
    """
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    try:
        with socket.socket(family, socket.SOCK_STREAM) as probe:
            probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as uvicorn does
            probe.bind((host, port))
    except OSError as exc:
        if exc.errno == errno.EADDRINUSE:
            why = "the port is in use (another server?); give another --port"
        elif exc.errno == errno.EACCES:
            why = "permission denied (ports below 1024 need privileges); give another --port"
        elif exc.errno == errno.EADDRNOTAVAIL:
            why = "not an address of this machine; give another --host"
        elif isinstance(exc, socket.gaierror):
            why = f"unknown host ({exc.strerror}); give another --host"
        else:
            why = exc.strerror or str(exc)
        raise UserError(f"cannot serve on {host} port {port}: {why}") from None
