"""``voicereward experiment``: the paper's grid (the group's own command, Tables 4 and 5 and
Figure 3) and its sub-commands ``sweep`` (baseline convergence vs image nuisance) and
``feedback-errors`` (what wrong feedback costs), over voicereward.experiments.

Every finished run is stored in the report folder's runs.sqlite, so a rerun resumes and
``--report-only`` rebuilds the report without training.
"""

from __future__ import annotations

import math

import click

from voicereward.cli import options as opt
from voicereward.cli import quiet
from voicereward.cli.teach import teach_command

FEEDBACK_ERRORS_GRID = ("runs", "episodes", "optimizers", "eval_split", "workers", "batch_size")
"""The options of ``feedback-errors`` that run_feedback_errors takes as they are, by name."""


def _trainer_gate(value: str | None) -> float | str | None:
    """The experiment's ``--min-confidence``: none given is no gate (the committed grids)."""
    return None if value is None else opt.probability_or(value, "calibrated")


def _load_average() -> str:
    import os

    average = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    return f"load average {average} at the end, {os.cpu_count()} cores"


def _hyperparameters(learning_rates: dict[str, float] | None) -> str:
    """The report's hyperparameter line: Table 3's, and any learning rate set instead."""
    text = "Table 3 defaults of voicereward.rl.dqn.DQNConfig"
    if not learning_rates:
        return text
    rates = ", ".join(
        f"{'every optimizer' if name == '*' else name} {rate:g}"
        for name, rate in learning_rates.items()
    )
    return f"{text}, except the learning rate: {rates}"


def _trained(count: int, seconds: float) -> str:
    """The report's line on the runs this command trained."""
    return f"{count} in {seconds:.0f} s ({_load_average()})"


def _level(item: str) -> float:
    """One ``--levels`` item: a nuisance level (the sweep checks that it lies in [0, 1])."""
    try:
        level = float(item)
    except ValueError:
        level = math.nan
    if not math.isfinite(level):
        raise ValueError(f"takes numbers, got {item!r}")
    return level


def _episode_bar(runs: int, episodes: int, disable: bool = False):
    """A progress bar over the episodes of ``runs`` runs, and the ``on_progress`` that moves
    it (the library's callback: runs done, runs in all, episodes newly trained). It shows on
    a terminal, unless ``disable`` or -q (:func:`voicereward.cli.quiet.progress`)."""
    from tqdm import tqdm

    disable = disable or not quiet.progress()
    bar = tqdm(total=runs * episodes, unit="ep", disable=disable, mininterval=1.0)

    def on_progress(done: int, total: int, new_episodes: int) -> None:
        if bar.n == 0 and new_episodes == 0 and done:  # runs already stored: not timed
            bar.total = (total - done) * episodes
        bar.update(new_episodes)
        bar.set_postfix_str(f"runs {done}/{total}", refresh=False)

    return bar, on_progress


@click.group("experiment", invoke_without_command=True)
@opt.runs_option()
@opt.episodes_option
@opt.optimizers_option()
@opt.learning_rate_option
@opt.list_option(
    "--feedback",
    choices=opt.FEEDBACK_SCHEDULES,
    help="Comma-separated or repeated feedback schedules [default: none,consec,prdc; Prdc-VF "
    "only with sgd and adam, as in the paper].",
)
@opt.trainer_option(
    "Who gives the feedback: voice (speech -> ASR -> sentiment, each clip computed once and "
    "cached), text (sentiment of the phrase text), oracle (exact +/-1)."
)
@opt.image_folder_option("Real table images (one sub-folder per state) instead of rendered ones.")
@opt.task_options
@opt.eval_split_option(
    "Images the convergence verdict is judged on: test (held-out) or train (the images the "
    "network trained on). Every run is judged on both and stores both."
)
@click.option(
    "--snr",
    type=opt.FINITE_FLOAT,
    default=None,
    help="Voice trainer: mix white noise into every clip at this SNR in dB [default: clean].",
)
@click.option(
    "--min-confidence",
    callback=lambda ctx, param, value: _trainer_gate(value),
    default=None,
    help="Voice trainer: the pipeline's confidence gate, a probability in 0-1 or 'calibrated' "
    "(the library's calibrated confidence and threshold); below it no feedback is given "
    "[default: no gate].",
)
@opt.range_option(
    "--flip-fraction",
    low=0.0,
    high=1.0,
    default=0.0,
    help="Adversarial trainer: flip the sign of this share of the feedbacks (drawn per run).",
)
@opt.report_folder_option("experiment", output=False)  # checked below: not for a sub-command
@opt.report_only_option
@opt.backend_options
@opt.parallel_options
@opt.json_option("Print the settings as JSON; no progress.")
@click.pass_context
@opt.friendly_errors
def experiment_command(
    ctx: click.Context,
    runs: int,
    episodes: int,
    optimizers: list[str] | None,
    learning_rates: dict[str, float] | None,
    feedback: list[str] | None,
    trainer: str,
    image_folder: str | None,
    nuisance: float | None,
    train_images: int,
    test_images: int,
    threshold: float,
    eval_split: str,
    snr: float | None,
    min_confidence: float | str | None,
    flip_fraction: float,
    out: str,
    report_only: bool,
    backend: str,
    address: str | None,
    workers: int | None,
    batch_size: int | None,
    as_json: bool,
) -> None:
    """Reproduce the paper's Tables 4 and 5 and Figure 3: train the grid, write the report.

    The task's conditions (images, convergence threshold, eval split) and the trainer's
    (speech noise, confidence gate, flipped signs) are part of every run's key and printed
    in the report's header.
    """
    if ctx.invoked_subcommand is not None:
        return
    opt.check_output_folder(out)
    import time
    from pathlib import Path

    from tqdm import tqdm

    from voicereward import experiments
    from voicereward.experiments.report import settings_json, summarise, write_report
    from voicereward.experiments.store import ResultStore

    specs = experiments.plan_grid(runs, episodes, optimizers, feedback, trainer, learning_rates)
    base = experiments.base_config(nuisance, image_folder, train_images, test_images, threshold)
    speech = {"snr_db": snr, "min_confidence": min_confidence, "flip_fraction": flip_fraction}
    kind = trainer if any(s.trainer != "none" for s in specs) else "oracle"
    out_dir = Path(out)
    store = ResultStore(out_dir / "runs.sqlite")
    started = time.perf_counter()
    if report_only:
        source = experiments.build_feedback_source(kind, compute=False, **speech)
        keys = experiments.grid_keys(specs, base, source.fingerprint, eval_split)
        computed = 0
    else:
        clip_bar = tqdm(
            desc="voice clips",
            unit="clip",
            disable=as_json or kind != "voice" or not quiet.progress(),
            leave=False,
        )

        def on_clip(done: int, total: int) -> None:
            clip_bar.total = total
            clip_bar.update(done - clip_bar.n)

        source = experiments.build_feedback_source(kind, on_clip=on_clip, **speech)
        clip_bar.close()
        bar, on_progress = _episode_bar(len(specs), episodes, disable=as_json)
        result = experiments.run_experiment(
            specs,
            store,
            base,
            backend,
            workers,
            batch_size,
            address,
            source,
            on_progress,
            eval_split,
        )
        bar.close()
        keys, computed = result.keys, result.computed
    records = store.get(keys)
    seconds = time.perf_counter() - started
    if report_only:
        trained = sum(r.summary.get("seconds", 0.0) for r in records)
        how = (
            f"none: rebuilt from the store with --report-only; the stored runs' training took "
            f"{trained / 60:.0f} min summed over runs (each run's share of its batch's wall "
            "time; parallel workers overlap)"
        )
    else:
        how = _trained(computed, seconds)
    images = base.task.images
    context = {
        "grid": f"{len(specs)} runs: {runs} per setting, {episodes} episodes each",
        "trainer": trainer,
        "images": (
            f"real images from {images.folder} (test fraction {images.test_fraction})"
            if images.folder
            else f"rendered, nuisance {images.nuisance:g}, {images.train_per_class} training "
            f"and {images.test_per_class} held-out images per state"
        ),
        "convergence judged on": (
            "held-out images (test)" if eval_split == "test" else "the training images (train)"
        ),
        "speech conditions": (
            f"SNR {'clean' if snr is None else f'{snr:g} dB'}, confidence gate "
            f"{'none' if min_confidence is None else min_confidence}, flipped signs "
            f"{flip_fraction:.0%}"
        ),
        "runs trained by this command": how,
        "hyperparameters": _hyperparameters(learning_rates),
        "threshold": base.convergence_threshold,
        "eval_split": eval_split,
    }
    report = write_report(records, out_dir, context, missing=len(specs) - len(records))
    store.close()
    if as_json:
        opt.echo_json(settings_json(summarise(records)))
        return
    for cell in summarise(records):
        low, high = cell.ci95
        paper = "-" if cell.paper_rate is None else f"{cell.paper_rate:.0%}"
        click.echo(
            f"{cell.optimizer:>8} {cell.feedback:>6}: {cell.converged}/{cell.runs} converged "
            f"({cell.rate:.0%}, 95% CI {low:.0%}-{high:.0%}; paper {paper})"
        )
    if len(records) < len(specs):
        hint = (
            " (voice-trainer runs are keyed by the clip values in the clip cache: use the "
            "VOICEREWARD_CACHE of the training)"
            if report_only and trainer == "voice"
            else ""
        )
        click.echo(f"{len(specs) - len(records)} runs of this grid are not stored yet{hint}")
    click.echo(f"wrote {report}")


@experiment_command.command("sweep")
@opt.list_option(
    "--levels",
    default="0,0.05,0.1,0.2,0.3,0.5,1.0",
    show_default=True,
    convert=_level,
    help="Comma-separated or repeated nuisance levels of the rendered images.",
)
@opt.runs_option(10, "Runs (seeds) per level and optimizer.")
@opt.episodes_option
@opt.optimizers_option()
@opt.learning_rate_option
@opt.image_count_options
@opt.threshold_option
@opt.report_folder_option("difficulty-sweep")
@opt.report_only_option
@opt.parallel_options
@opt.friendly_errors
def experiment_sweep_command(
    levels: list[float] | None,
    runs: int,
    episodes: int,
    optimizers: list[str] | None,
    learning_rates: dict[str, float] | None,
    train_images: int,
    test_images: int,
    threshold: float,
    out: str,
    report_only: bool,
    workers: int | None,
    batch_size: int | None,
) -> None:
    """Baseline convergence vs image nuisance, judged on held-out and training images; picks
    the condition whose baseline rates are closest to the paper's."""
    import time
    from pathlib import Path

    from voicereward import experiments
    from voicereward.experiments import sweep as experiment_sweep
    from voicereward.experiments.store import ResultStore

    level_list = levels or []
    base = experiments.base_config(None, None, train_images, test_images, threshold)
    specs = experiment_sweep.plan_sweep(
        level_list, runs, episodes, optimizers, base, learning_rates
    )
    out_dir = Path(out)
    started = time.perf_counter()
    with ResultStore(out_dir / "runs.sqlite") as store:
        if report_only:
            records = experiment_sweep.sweep_records(specs, store, base)
            how = "none: rebuilt from the store with --report-only"
        else:
            bar, on_progress = _episode_bar(len(specs), episodes)
            records, computed = experiment_sweep.run_sweep(
                specs, store, base, workers, batch_size, on_progress
            )
            bar.close()
            how = _trained(computed, time.perf_counter() - started)
    context = {
        "sweep": f"{len(specs)} runs: {runs} per level and optimizer, {episodes} episodes each",
        "nuisance levels": ", ".join(f"{level:g}" for level in sorted(set(level_list))),
        "images": f"rendered, {train_images} training and {test_images} held-out per state",
        "runs trained by this command": how,
        "hyperparameters": _hyperparameters(learning_rates),
        "threshold": threshold,
    }
    missing = len(specs) - len(records["test"])
    report = experiment_sweep.write_sweep_report(records, out_dir, context, missing)
    for row in experiment_sweep.conditions(experiment_sweep.sweep_table(records)):
        distance = "-" if row["distance"] is None else f"{row['distance']:.3f}"
        click.echo(
            f"nuisance {row['nuisance']:g} on {row['eval_split']}: distance to the paper "
            f"{distance} ({row['runs']} runs per optimizer)"
        )
    if missing:
        click.echo(f"{missing} runs of this sweep are not stored yet")
    click.echo(f"wrote {report}")


@experiment_command.command("feedback-errors")
@opt.runs_option()
@opt.episodes_option
@opt.optimizers_option("adam,sgd")
@opt.task_options
@opt.eval_split_option("Images the convergence verdict is judged on: test (held-out) or train.")
@opt.report_folder_option("feedback-errors", "Report folder.")
@opt.file_option(
    "--store",
    "store_path",
    help="The SQLite store of finished runs [default: OUT/runs.sqlite]; give a paper-matched "
    "grid's store to reuse its baseline and clean-voice runs.",
)
@opt.report_only_option
@opt.parallel_options
@click.pass_context
@opt.friendly_errors
def experiment_feedback_errors_command(
    ctx: click.Context,
    runs: int,
    episodes: int,
    optimizers: list[str],
    nuisance: float | None,
    train_images: int,
    test_images: int,
    threshold: float,
    eval_split: str,
    out: str,
    store_path: str | None,
    report_only: bool,
    workers: int | None,
    batch_size: int | None,
) -> None:
    """What wrong feedback costs: Consec-VF with the oracle, the voice pipeline (clean, 10 dB,
    10 dB gated) and sign-flipping trainers, with the wrong-sign feedbacks each gave."""
    import time
    from pathlib import Path

    from voicereward import experiments
    from voicereward.experiments import feedback_errors as errors
    from voicereward.experiments.store import ResultStore

    base = experiments.base_config(nuisance, None, train_images, test_images, threshold)
    out_dir = Path(out)
    started = time.perf_counter()

    def on_condition(name: str) -> None:
        quiet.note(f"{name} ({time.perf_counter() - started:.0f} s)")

    with ResultStore(store_path or out_dir / "runs.sqlite") as store:
        records, trained = errors.run_feedback_errors(
            store,
            base,
            **{name: ctx.params[name] for name in FEEDBACK_ERRORS_GRID},
            compute=not report_only,
            on_condition=None if report_only else on_condition,
        )
    images = base.task.images
    context = {
        "runs": f"{runs} per trainer and optimizer, {episodes} episodes each",
        "images": f"rendered, nuisance {images.nuisance:g}, {images.train_per_class} training "
        f"and {images.test_per_class} held-out per state",
        "convergence": f"every state >= {threshold:.0%} optimal, judged on the "
        + ("held-out images" if eval_split == "test" else "training images"),
        "runs trained by this command": (
            "none: rebuilt from the store with --report-only"
            if report_only
            else _trained(trained, time.perf_counter() - started)
        ),
    }
    expected = (1 + len(errors.TRAINER_CONDITIONS)) * runs * len(optimizers)
    missing = expected - sum(len(r) for r in records.values())
    report = errors.write_feedback_errors_report(records, out_dir, context, missing)
    for row in errors.summarise_conditions(records):
        click.echo(
            f"{row['condition']:>34} {row['optimizer']:>5}: {row['converged']}/{row['runs']} "
            f"converged, {row['wrong_sign_per_run']:.1f} wrong-sign and {row['none_per_run']:.1f}"
            " missing feedbacks per run"
        )
    if missing:
        click.echo(f"{missing} runs are not stored yet")
    click.echo(f"wrote {report}")


experiment_command.add_command(teach_command)
