"""Measuring and calibrating the pipeline: ``eval`` (voicereward.reward.evaluation) measures
recognition rates and harm on a clip set, ``calibrate`` (voicereward.reward.calibration_fit)
refits the calibrated confidence and its default gate."""

from __future__ import annotations

import sys

import click

from voicereward.cli import options as opt
from voicereward.cli import quiet


@click.command("eval")
@opt.file_option(
    "--manifest",
    help="CSV of your own recordings (columns path,text,label,voice,condition; paths "
    "relative to the CSV). Default: speak the dataset with synthesized voices.",
)
@opt.voices_option(
    "Comma-separated or repeated voices for the synthesized set: espeak-ng names and/or "
    "hibari:heart, piper:joe (default: en-us,en-gb,en-us+f3 and the installed neural voices)."
)
@opt.snr_option(
    ("clean", "10"),
    "Noise conditions of the synthesized set: 'clean' or an SNR in dB (comma-separated or "
    "repeated).",
)
@opt.speech_options
@opt.sentiment_option
@opt.gate_option
@click.option(
    "--runs",
    type=opt.count(1, opt.MAX_RUNS),
    default=1,
    show_default=True,
    help="Repeat the measurement N times.",
)
@opt.json_option("Print the figures as JSON.")
@click.option("--mistakes", is_flag=True, help="Also list every clip the pipeline got wrong.")
@opt.folder_option(
    "--plots",
    "plots_dir",
    output=True,
    help="Write risk_coverage.png and reliability.png into this folder.",
)
@click.option(
    "--skip-bad",
    is_flag=True,
    help="Evaluate a manifest's usable clips and list the unreadable ones (default: an "
    "unreadable clip is an error, exit 2, before any model loads).",
)
@opt.friendly_errors
def eval_command(
    manifest: str | None,
    voices: list[str] | None,
    snrs: list[float | None],
    speech: opt.Speech,
    sentiment_model: str | None,
    min_confidence: str | None,
    runs: int,
    as_json: bool,
    mistakes: bool,
    plots_dir: str | None,
    skip_bad: bool,
) -> None:
    """Measure recognition rates (paper: 86% / 96%) and harm: wrong-sign and abstention rates."""
    import tempfile

    from tqdm import tqdm

    from voicereward.reward import evaluation
    from voicereward.reward.pipeline import VoiceFeedback
    from voicereward.speech import tts

    # a bad voice or manifest fails before the models take seconds to load
    if voices:
        tts.check_voices(voices)
    clips, skipped = None, []
    if manifest:  # every clip decoded once: an unreadable one is an error, not an abstention
        clips, skipped = evaluation.check_audio(
            evaluation.read_manifest(manifest), skip_unreadable=skip_bad
        )
        for bad in skipped:
            click.echo(f"skipped {bad['path']}: {bad['error']}", err=True)
    feedback = VoiceFeedback(
        speech.asr_engine,
        sentiment_model,
        asr_options=speech.engine_options(),
        **opt.gate(min_confidence),
    )
    with tempfile.TemporaryDirectory(prefix="voicereward-eval-") as scratch:
        if clips is None:
            quiet.note("synthesizing the dataset...")
            clips = evaluation.synthesize_dataset(
                scratch, voices, snrs or evaluation.DEFAULT_SNRS_DB
            )
        bar_off = not quiet.progress()
        with tqdm(total=len(clips) * runs, unit="clip", file=sys.stderr, disable=bar_off) as bar:
            result = evaluation.evaluate(feedback, clips, runs=runs, progress=bar.update)
    if not mistakes:
        result.pop("mistakes")
    if manifest:
        result["skipped_unreadable"] = skipped
    if plots_dir:
        for path in evaluation.write_plots(result, plots_dir):
            click.echo(f"wrote {path}", err=True)
    if as_json:
        opt.echo_json(result, indent=1)
    else:
        click.echo(evaluation.format_report(result))
        for m in result.get("mistakes", []):
            click.echo(
                f"  {m['voice']}/{m['condition']}: {m['text']!r} -> "
                f"{m['transcript']!r} reward={m['reward']} {m['reason'] or ''}"
            )


@click.command("calibrate")
@opt.file_option(
    "--out",
    output=True,
    help="Where to write the calibrator JSON (default: the package's "
    "voicereward/data/calibrator.json).",
)
@opt.folder_option(
    "--results",
    "results_dir",
    default="eval/results/calibration",
    output=True,
    help="Folder for report.json, reliability.png and risk_coverage.png.",
)
@opt.sentiment_option
@click.option("--no-cache", is_flag=True, help="Transcribe every clip again.")
@opt.friendly_errors
def calibrate_command(
    out: str | None, results_dir: str, sentiment_model: str | None, no_cache: bool
) -> None:
    """Fit the calibrated confidence and choose the default min_confidence (minutes).

    No clip is in two splits: espeak-ng voices are each in one of fit, validation (the
    threshold, with the neural voice's other half of the phrases) and test; the test phrases
    and one neural voice family are held out of both; see voicereward.reward.calibration_fit.
    """
    from voicereward.reward import calibration_fit

    meta = calibration_fit.fit(
        out,
        results_dir=results_dir,
        sentiment=sentiment_model,
        use_cache=not no_cache,
        progress=quiet.note,
    )
    for split, conditions in meta["by_condition"].items():
        for condition, figures in conditions.items():
            gated = figures["gated"]
            target = figures.get("target")
            verdict = (
                "" if target is None else ("  target met" if target["met"] else "  target missed")
            )
            click.echo(
                f"{split:<19} {condition:<7} coverage {gated['coverage']:6.1%}  wrong sign "
                f"{gated['wrong_sign_rate']:5.1%} (always answering: "
                f"{figures['always_answer']['wrong_sign_rate']:5.1%}){verdict}"
            )
    click.echo(f"ECE: {', '.join(f'{k} {v:.3f}' for k, v in meta['ece'].items() if v is not None)}")
    click.echo(
        f"stricter threshold (the espeak-ng validation clips' choice): "
        f"{meta['strict_threshold']:.2f}; its figures are under 'strict' in report.json"
    )
