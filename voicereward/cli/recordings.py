"""Your own voice, end to end: ``record`` speaks labelled phrases into the microphone and
``session export`` turns a live session's recordings into a manifest, both for
``voicereward eval --manifest`` (voicereward.live.recording, voicereward.live.export). The
server is imported when the command runs, so that a test can replace
``voicereward.live.recording.serve``."""

from __future__ import annotations

from pathlib import Path

import click

from voicereward.cli import options as opt


@click.command("record")
@opt.folder_option(
    "--out",
    "out_dir",
    required=True,
    output=True,
    help="Folder of the recordings: clips/NNNN.wav and manifest.csv (for voicereward eval "
    "--manifest); an existing one is resumed with the phrases not recorded yet.",
)
@opt.file_option(
    "--phrases",
    help="CSV with columns text,label (label 1 or -1) of the phrases to record. Default: "
    "the 100 phrases of the feedback dataset.",
)
@opt.server_options
@opt.range_option(
    "--max-seconds", low=1.0, high=30.0, default=10.0, help="Longest recording accepted."
)
@opt.friendly_errors
def record_command(
    out_dir: str, phrases: str | None, host: str, port: int, max_seconds: float
) -> None:
    """Record yourself saying labelled feedback phrases, in a local web page.

    Open the printed address, say each phrase shown with the meaning shown (praise or
    criticism), one recording each. Every clip is saved at once; Ctrl+C stops, and a rerun
    with the same --out goes on where it stopped. Then measure the pipeline on your voice
    with voicereward eval --manifest OUT/manifest.csv.
    """
    opt.check_port(host, port)  # before anything is read or written
    from voicereward.live import recording
    from voicereward.live.access import AccessPolicy

    prompts = recording.read_prompts(phrases) if phrases else recording.dataset_prompts()
    clips = recording.ClipFolder(out_dir, prompts, max_seconds=max_seconds)
    state = clips.state()
    manifest = Path(out_dir) / recording.MANIFEST_FILE
    click.echo(f"{state['recorded']} of {state['total']} phrases recorded in {out_dir}")
    access = AccessPolicy.for_host(host)
    if access.token is not None:
        click.echo(f"serving on {host}: the page and API need the token in this address")
    click.echo(f"open {access.url(host, port)} in a browser; Ctrl+C stops (every clip is saved)")
    recording.serve(clips, host, port, access)
    state = clips.state()
    click.echo(f"{state['recorded']} of {state['total']} phrases recorded in {out_dir}")
    if state["recorded"]:
        click.echo(f"measure the pipeline on your voice: voicereward eval --manifest {manifest}")


@click.group("session")
def session_group() -> None:
    """Work with the folder of a `voicereward live` session."""


@session_group.command("export")
@click.argument("session_dir", type=click.Path(file_okay=False))
@opt.file_option(
    "--out",
    output=True,
    help="Manifest CSV to write (paths relative to it) [default: SESSION_DIR/manifest.csv].",
)
@click.option(
    "--guess-labels",
    is_flag=True,
    help="Label the events of sessions recorded before the task's outcome was logged by the "
    "sign of the pipeline's own reward. Such labels measure nothing until you correct them "
    "by hand: eval would grade the pipeline against its own answers.",
)
@click.option(
    "--keep-unheard",
    is_flag=True,
    help="Also write the utterances in which nothing was heard, with an empty text for you "
    "to fill in (eval refuses the manifest until every text is there).",
)
@click.option("--force", is_flag=True, help="Replace an existing manifest (and its corrections).")
@opt.json_option("Print what was written and left out as JSON.")
@opt.friendly_errors
def export_command(
    session_dir: str,
    out: str | None,
    guess_labels: bool,
    keep_unheard: bool,
    force: bool,
    as_json: bool,
) -> None:
    """Write a live session's recordings as a manifest for voicereward eval --manifest.

    One row per feedback utterance: its audio, the transcript the pipeline heard (correct
    it by hand to what you said), the sign the robot's step called for (+1 when it reached
    the target), voice "me", condition "live".
    """
    from voicereward.live.export import export_session

    summary = export_session(
        session_dir, out, guess_labels=guess_labels, keep_unheard=keep_unheard, overwrite=force
    )
    if as_json:
        opt.echo_json(summary.to_dict(), indent=2)
        return
    click.echo(f"wrote {summary.rows} clips to {summary.manifest}")
    no_outcome = "nor a reward to guess from" if guess_labels else "(see --guess-labels)"
    left_out = {
        f"without the task's outcome {no_outcome}": summary.without_outcome,
        "in which nothing was heard (see --keep-unheard)": summary.unheard,
        "whose audio file is missing": summary.missing_audio,
    }
    for why, count in left_out.items():
        if count:
            click.echo(f"left out {count} utterances {why}")
    click.echo(
        "the texts are what the speech recognizer heard, not what you said: check and correct "
        f"every text in {summary.manifest} by hand before voicereward eval --manifest "
        f"{summary.manifest} (uncorrected, the ASR rate compares the recognizer with itself)"
    )
    if summary.unheard_kept:
        click.echo(f"{summary.unheard_kept} rows have an empty text: fill in what you said")
    if summary.labelled_by_reward:
        click.echo(
            f"warning: {summary.labelled_by_reward} labels are the pipeline's own reward sign, "
            "not the task's outcome: eval's sign rates on those rows measure nothing until you "
            "check each label by hand"
        )
