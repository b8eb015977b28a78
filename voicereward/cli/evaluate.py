"""Measuring and calibrating the pipeline: ``eval`` (voicereward.reward.evaluation) measures
recognition rates and harm on a clip set, ``calibrate`` (voicereward.reward.calibration_fit)
refits the calibrated confidence and its default gate."""

from __future__ import annotations

import sys

import click

from voicereward.cli import options as opt
from voicereward.cli import quiet
from voicereward.corpora import NATURAL_SPLITS, NATURAL_VOICES
from voicereward.reward.intent_eval import INTENT_SPLITS


@click.command("eval")
@opt.file_option(
    "--manifest",
    help="CSV of your own recordings (columns path,text,label,voice,condition; paths "
    "relative to the CSV; optional kind,words columns add the per-kind and per-length "
    "breakdown, and with kind a label 0 marks a clip with no verdict; optional intent,advice "
    "columns give the --intents figures instead). Default: speak the dataset with "
    "synthesized voices.",
)
@click.option(
    "--natural",
    type=click.Choice(NATURAL_SPLITS),
    default=None,
    help="Speak this split of the natural-feedback corpus (corpora/natural) instead of the "
    "dataset, with its own voices, and break the figures down by kind and length. The "
    "evaluation split is frozen: read it once, with settings chosen on validation.",
)
@click.option(
    "--intents",
    type=click.Choice(INTENT_SPLITS),
    default=None,
    help="Speak this intent list (corpora/intents) instead of the dataset and score what was "
    "understood: intent and a correction's direction, wrong directions (harm) apart from "
    "abstentions. Default voices piper:joe,en-us+m7 (en-us+m7 without Piper). The "
    "evaluation list is frozen: read it once, at the end.",
)
@click.option(
    "--limit",
    type=opt.count(1, opt.MAX_RUNS),
    default=None,
    metavar="N",
    help="With --natural: only the first N utterances of each kind; with --intents, of each "
    "intent and correction direction (a quick run).",
)
@opt.voices_option(
    "Comma-separated or repeated voices for the synthesized set: espeak-ng names and/or "
    "hibari:heart, piper:joe (default: en-us,en-gb,en-us+f3 and the installed neural voices; "
    "with --natural, the split's voices)."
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
    natural: str | None,
    intents: str | None,
    limit: int | None,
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

    from voicereward.reward import evaluation, intent_eval, natural_eval
    from voicereward.reward.pipeline import VoiceFeedback
    from voicereward.speech import tts

    given = [
        n
        for n, v in (("--natural", natural), ("--intents", intents), ("--manifest", manifest))
        if v
    ]
    if len(given) > 1:
        raise click.UsageError(f"give {' or '.join(given)}, not both")
    if limit is not None and not (natural or intents):
        raise click.UsageError(
            "--limit takes the first utterances of a --natural split or an --intents list"
        )
    # a bad voice or manifest fails before the models take seconds to load
    if intents and not voices:
        voices, missing = intent_eval.default_voices()
        if missing:
            quiet.note(missing)
    if voices or natural:
        tts.check_voices(voices or NATURAL_VOICES[natural])
    clips, skipped = None, []
    if manifest:  # every clip decoded once: an unreadable one is an error, not an abstention
        clips, skipped = evaluation.check_audio(
            evaluation.read_manifest(manifest), skip_unreadable=skip_bad
        )
        for bad in skipped:
            click.echo(f"skipped {bad['path']}: {bad['error']}", err=True)
    of_intents = bool(intents) or (clips is not None and intent_eval.has_intents(clips))
    if of_intents and (runs > 1 or plots_dir):
        raise click.UsageError(
            "the intent figures hear each clip once and draw no plots: leave out --runs and --plots"
        )
    feedback = VoiceFeedback(
        speech.asr_engine,
        sentiment_model,
        asr_options=speech.engine_options(),
        intents=True if of_intents else None,
        **opt.gate(min_confidence),
    )
    with tempfile.TemporaryDirectory(prefix="voicereward-eval-") as scratch:
        if intents:
            quiet.note(f"synthesizing the intent list {intents}...")
            clips = intent_eval.synthesize_intents(
                intents, scratch, voices, snrs or evaluation.DEFAULT_SNRS_DB, limit=limit
            )
        elif natural:
            quiet.note(f"synthesizing the natural corpus's {natural} split...")
            clips = natural_eval.synthesize_natural(
                natural, scratch, voices, snrs or evaluation.DEFAULT_SNRS_DB, limit=limit
            )
        elif clips is None:
            quiet.note("synthesizing the dataset...")
            clips = evaluation.synthesize_dataset(
                scratch, voices, snrs or evaluation.DEFAULT_SNRS_DB
            )
        # the natural corpus, or a manifest with kinds (intents take precedence)
        by_kind = not of_intents and natural_eval.has_kinds(clips)
        bar_off = not quiet.progress()
        if of_intents:
            with tqdm(total=len(clips), unit="clip", file=sys.stderr, disable=bar_off) as bar:
                result = intent_eval.evaluate_intents(feedback, clips, progress=bar.update)
        else:
            measure = natural_eval.evaluate_natural if by_kind else evaluation.evaluate
            total = sum(runs if c.label or not by_kind else 1 for c in clips)  # no verdict: once
            with tqdm(total=total, unit="clip", file=sys.stderr, disable=bar_off) as bar:
                result = measure(feedback, clips, runs=runs, progress=bar.update)
    if natural:
        result["natural_split"] = natural
        result["limit_per_kind"] = limit
    if intents:
        result["intent_list"] = intents
        result["limit_per_label"] = limit
    if not mistakes:
        result.pop("mistakes")
    if manifest:
        result["skipped_unreadable"] = skipped
    if plots_dir:
        for path in evaluation.write_plots(result, plots_dir):
            click.echo(f"wrote {path}", err=True)
    if as_json:
        opt.echo_json(result, indent=1)
        return
    if of_intents:
        click.echo(intent_eval.format_intent_report(result))
    else:
        click.echo((natural_eval.format_report if by_kind else evaluation.format_report)(result))
    for m in result.get("mistakes", []):
        heard = f"heard {m['heard']} " if of_intents else ""
        click.echo(
            f"  {m['voice']}/{m['condition']}: {m['text']!r} -> {m['transcript']!r} "
            f"{heard}reward={m['reward']} {m['reason'] or ''}"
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
    default="eval/results/natural/gate",
    output=True,
    help="Folder for report.json, reliability.png and risk_coverage.png.",
)
@opt.sentiment_option
@click.option("--no-cache", is_flag=True, help="Transcribe every clip again.")
@opt.friendly_errors
def calibrate_command(
    out: str | None, results_dir: str, sentiment_model: str | None, no_cache: bool
) -> None:
    """Fit the calibrated confidence and choose the default min_confidence (minutes; an hour
    on two cores when no transcript is cached).

    Fitted on the natural corpus's fit split (its voices, clean and 10 dB) and the dataset as
    `voicereward eval` speaks it; the threshold is the lowest meeting the corpus rule on the
    validation split (wrong sign <= 3% clean, <= 5% at 10 dB) with the dataset's wrong sign
    <= 4%; the evaluation split is never read. See voicereward.reward.calibration_fit.
    """
    from voicereward.reward import calibration_fit

    meta = calibration_fit.fit(
        out,
        results_dir=results_dir,
        sentiment=sentiment_model,
        use_cache=not no_cache,
        progress=quiet.note,
    )
    figures = meta["figures"]
    groups = {f"validation {c}": f for c, f in figures["validation"]["by_condition"].items()} | {
        f"dataset {c}": f for c, f in figures["dataset"]["by_condition"].items()
    }
    for name, f in groups.items():
        gated, always = f["gated"], f["always"]
        click.echo(
            f"{name:<19} coverage {gated['coverage']:6.1%}  wrong sign "
            f"{gated['wrong_sign_rate']:5.1%} (always answering: {always['wrong_sign_rate']:5.1%})"
        )
    verdict = "meets the rule" if meta["rule_met"] else "NO threshold meets the rule"
    click.echo(
        f"min_confidence {figures['threshold']:.2f} ({verdict}); validation ECE "
        f"{figures['validation']['ece']:.3f}"
    )
