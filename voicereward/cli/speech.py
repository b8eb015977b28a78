"""The audio commands: ``synth`` (voicereward.speech.tts), ``transcribe``
(voicereward.speech.asr) and ``reward`` (voicereward.reward.pipeline, audio to feedback value).

``transcribe`` and ``reward`` read audio FILES: each prints the files it could read and exits
with :data:`~voicereward.cli.options.EXIT_CODES`' status.
"""

from __future__ import annotations

import sys

import click

from voicereward.cli import options as opt
from voicereward.errors import UserError


def _split_list(value: str) -> list[str]:
    return [item.strip() for item in value.split(",") if item.strip()]


@click.command("synth")
@opt.folder_option("--out", required=True, help="Output folder.")
@click.option(
    "--voices",
    default=None,
    help="Comma-separated voices: espeak-ng names (en-us, en-gb+f3...) and/or the neural "
    "hibari:heart and piper:joe (the latter with the piper extra). Default: the built-in "
    "espeak-ng English voices.",
)
@click.option(
    "--snr",
    default="clean",
    show_default=True,
    help="Comma-separated conditions: 'clean' and/or white-noise SNRs in dB, e.g. clean,10,5.",
)
@click.option("--rate", default=175, show_default=True, help="Speaking rate, words per minute.")
@click.option("--pitch", default=50, show_default=True, help="Base pitch, 0-100.")
@opt.seed_option("Seed of the added noise.")
@click.option(
    "--dataset",
    "dataset_path",
    default=None,
    type=click.Path(exists=True, dir_okay=False),
    help="Phrase CSV to speak (default: the 100-phrase dataset).",
)
@opt.friendly_errors
def synth_command(
    out: str,
    voices: str | None,
    snr: str,
    rate: int,
    pitch: int,
    seed: int,
    dataset_path: str | None,
) -> None:
    """Speak the dataset with synthesized voices: WAV files plus manifest.csv in OUT."""
    from voicereward.corpora import load_dataset
    from voicereward.speech import tts

    try:
        snrs = [None if item == "clean" else float(item) for item in _split_list(snr)]
    except ValueError as exc:
        raise UserError(f"--snr takes 'clean' or numbers in dB, got {snr!r}") from exc
    phrases = [tts.SpokenPhrase(p.text, p.label) for p in load_dataset(dataset_path)]
    manifest = tts.write_synthesized_set(
        phrases,
        out,
        voices=_split_list(voices) if voices else tts.DEFAULT_VOICES,
        snrs_db=snrs,
        rate=rate,
        pitch=pitch,
        seed=seed,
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

    recogniser = load_engine(speech.asr_engine, **speech.engine_options())
    status = 0
    for file in files:
        if opt.not_a_file(file):
            status = 2
            continue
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
@click.option("--scale", default=1.0, show_default=True, help="Multiplier on the score.")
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

    feedback = VoiceFeedback(
        speech.asr_engine,
        sentiment_model,
        scale=scale,
        asr_options=speech.engine_options(),
        **opt.gate(min_confidence),
    )
    status = 0
    for path in files:
        if opt.not_a_file(path):
            status = 2
            continue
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
