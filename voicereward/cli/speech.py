"""The audio commands: ``synth`` (voicereward.speech.tts), ``transcribe``
(voicereward.speech.asr) and ``reward`` (voicereward.reward.pipeline, audio to feedback value).

``transcribe`` and ``reward`` read audio FILES: each prints the files it could read and exits
with :data:`~voicereward.cli.options.EXIT_CODES`' status.
"""

from __future__ import annotations

import sys

import click

from voicereward.cli import options as opt


def usable_files(files: tuple[str, ...]) -> tuple[list[str], int]:
    """The FILES that are files, each other one named on stderr (before a model loads), and
    the exit status so far: 2 when some FILE is missing or not a file."""
    usable = [file for file in files if not opt.not_a_file(file)]
    return usable, 0 if len(usable) == len(files) else 2


@click.command("synth")
@opt.folder_option("--out", required=True, output=True, help="Output folder.")
@opt.voices_option(
    "Comma-separated or repeated voices: espeak-ng names (en-us, en-gb+f3...) and/or the "
    "neural hibari:heart and piper:joe (the latter with the piper extra). Default: the "
    "built-in espeak-ng English voices."
)
@opt.snr_option(
    ("clean",),
    "Comma-separated or repeated conditions: 'clean' and/or white-noise SNRs in dB, e.g. "
    "clean,10,5.",
)
@click.option(
    "--rate",
    type=opt.count(1, 10_000),
    default=175,
    show_default=True,
    help="Speaking rate, words per minute.",
)
@click.option(
    "--pitch", type=opt.count(0, 100), default=50, show_default=True, help="Base pitch, 0-100."
)
@opt.seed_option("Seed of the added noise.")
@click.option(
    "--dataset",
    "dataset_path",
    default=None,
    type=click.Path(exists=True, dir_okay=False),
    help="Phrase CSV to speak: the dataset's format or just the columns text,label (label "
    "1/-1 or positive/negative). Default: the 100-phrase dataset.",
)
@opt.friendly_errors
def synth_command(
    out: str,
    voices: list[str] | None,
    snrs: list[float | None],
    rate: int,
    pitch: int,
    seed: int,
    dataset_path: str | None,
) -> None:
    """Speak the dataset with synthesized voices: WAV files plus manifest.csv in OUT."""
    from voicereward.corpora import load_labelled_texts
    from voicereward.speech import tts

    voices = voices or list(tts.DEFAULT_VOICES)
    tts.check_voices(voices)
    phrases = [tts.SpokenPhrase(text, label) for text, label in load_labelled_texts(dataset_path)]
    manifest = tts.write_synthesized_set(
        phrases, out, voices=voices, snrs_db=snrs or [None], rate=rate, pitch=pitch, seed=seed
    )
    click.echo(f"wrote {manifest}")


@click.command("transcribe", epilog=opt.EXIT_CODES)
@click.argument("files", nargs=-1, required=True, type=click.Path())
@opt.speech_options
@opt.json_option("Print one JSON object per file.")
@opt.friendly_errors
def transcribe_command(files: tuple[str, ...], speech: opt.Speech, as_json: bool) -> None:
    """Transcribe audio FILES offline and print what was heard."""
    import dataclasses

    from voicereward.speech.asr import load_engine
    from voicereward.speech.audio import AudioError

    options = speech.engine_options()
    usable, status = usable_files(files)
    if not usable:
        sys.exit(status)
    recogniser = load_engine(speech.asr_engine, **options)
    for file in usable:
        try:
            transcript = recogniser.transcribe(file)
        except AudioError as exc:
            click.echo(f"error: {exc}", err=True)
            status = max(status, 1)
            continue
        if as_json:
            opt.echo_json({"file": file, **dataclasses.asdict(transcript)})
        else:
            shown = transcript.text or f"({transcript.reason})"
            click.echo(f"{file}\t{shown}")
    if status:
        sys.exit(status)


@click.command("reward", epilog=opt.EXIT_CODES)
@click.argument("files", nargs=-1, required=True, type=click.Path())
@opt.speech_options
@opt.sentiment_option
@click.option(
    "--scale",
    type=opt.FINITE_FLOAT,
    default=1.0,
    show_default=True,
    help="Multiplier on the score.",
)
@opt.gate_option
@opt.json_option("One JSON object per line.")
@opt.friendly_errors
def reward_command(
    files: tuple[str, ...],
    speech: opt.Speech,
    sentiment_model: str | None,
    scale: float,
    min_confidence: str | None,
    as_json: bool,
) -> None:
    """Transcript and feedback value of each audio FILE (the models load once)."""
    from voicereward.reward.pipeline import VoiceFeedback

    asr_options, gate = speech.engine_options(), opt.gate(min_confidence)
    usable, status = usable_files(files)
    if not usable:
        sys.exit(status)
    feedback = VoiceFeedback(
        speech.asr_engine, sentiment_model, scale=scale, asr_options=asr_options, **gate
    )
    for path in usable:
        result = feedback(path)
        if result.reason is not None and result.reason.startswith("invalid audio"):
            status = max(status, 1)  # still printed: the reason says what is wrong
        if as_json:
            opt.echo_json({"path": path, "text": result.transcript, **result.to_dict()})
        else:
            value = "none" if result.reward is None else f"{result.reward:+.3f}"
            why = f"  ({result.reason})" if result.reason else ""
            click.echo(f"{path}\t{value}\t{result.transcript!r}{why}")
    if status:
        sys.exit(status)
