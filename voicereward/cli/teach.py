"""``voicereward experiment teach``: the teaching study, over voicereward.experiments.teach."""

from __future__ import annotations

import click

from voicereward.cli import options as opt
from voicereward.cli import quiet

STUDIES = ("feedback", "advice", "advice-voice")
STUDY_OUT = {
    "advice": "eval/results/teach-advice",
    "advice-voice": "eval/results/teach-advice-voice",
}


@click.command("teach")
@click.option(
    "--study",
    type=click.Choice(STUDIES),
    default="feedback",
    show_default=True,
    help="feedback: the issue-29 study (learners x modes x trainers); advice: the exact "
    "person as the only teacher, clean images, policy shaping and TAMER with 0, 50% and 100% "
    "of criticism spoken as corrections, and corrections that mislead; advice-voice: the same "
    "learners taught by the clean voice pipeline (the library's gate and the learners' gate), "
    "with 0 and 100% of criticism spoken as corrections through it (reports in "
    f"{' and '.join(STUDY_OUT.values())} unless --out says otherwise).",
)
@opt.runs_option()
@opt.list_option(
    "--optimizers",
    default="sgd,adam,adagrad",
    show_default=True,
    choices=opt.OPTIMIZERS,
    help="Comma-separated or repeated optimizers of the reward learner in the reward='table1' "
    "cells (Adadelta's baseline converges in none of 30 runs at Table 3's rate: nothing to "
    "speed up).",
)
@click.option(
    "--budget",
    type=opt.count(1, 100_000),
    default=150,
    show_default=True,
    help="Feedbacks a person speaks in a reward='none' run (exact, careless and clean voice; "
    "every cell of the advice study).",
)
@click.option(
    "--noisy-budget",
    type=opt.count(1, 100_000),
    default=250,
    show_default=True,
    help="... for the 10 dB voice and the paper-matched (nuisance 0.2) images.",
)
@click.option(
    "--reward-budget",
    type=opt.count(1, 100_000),
    default=100,
    show_default=True,
    help="Feedbacks in a reward='table1' run (Table 3's 100).",
)
@opt.report_folder_option("eval/results/teach")
@opt.report_only_option
@opt.backend_options
@click.option(
    "--workers",
    default=None,
    type=click.IntRange(1, 4096),
    help="Local processes, one run at a time each [default: one per core].",
)
@opt.friendly_errors
def teach_command(
    study: str,
    runs: int,
    optimizers: list[str],
    budget: int,
    noisy_budget: int,
    reward_budget: int,
    out: str,
    report_only: bool,
    backend: str,
    address: str | None,
    workers: int | None,
) -> None:
    """What a person's spoken feedback teaches the robot.

    Learners (TAMER, TAMER+RL where there is a reward, policy shaping, and the paper's DQN
    with r + f) x task modes (reward='none': the person is the only teacher; 'table1': the
    paper's reward too) x simulated people (exact; careless: 20% wrong signs, 30% silent
    steps; the voice pipeline clean and at 10 dB), RUNS runs per cell, each person with a
    reaction delay and utterances that last, feedback credited by the speech credit window.
    Reports the share of runs that reach every state >= 95% optimal within the budget (95%
    Wilson intervals), feedbacks and environment steps to it (median, quartiles), and tests
    against the paper's DQN and the no-feedback baseline; resumable (OUT/runs.sqlite).
    With --study advice: the same figures for a person who corrects (says what the robot
    should have done), tested against evaluative feedback alone; --study advice-voice: the
    same, the corrections spoken through the voice pipeline.
    """
    import time
    from pathlib import Path

    from voicereward.experiments import teach
    from voicereward.experiments.store import ResultStore
    from voicereward.experiments.teach_report import write_teach_report

    if study in STUDY_OUT:
        plan = (teach.advice_plan if study == "advice" else teach.advice_voice_plan)(runs, budget)
        source = click.get_current_context().get_parameter_source("out")
        if source == click.core.ParameterSource.DEFAULT:
            out = STUDY_OUT[study]
    else:
        plan = teach.default_plan(runs, optimizers, budget, noisy_budget, reward_budget)
    out_dir = Path(out)
    started = time.perf_counter()

    def on_progress(done: int, total: int) -> None:
        quiet.note(f"{done}/{total} runs ({time.perf_counter() - started:.0f} s)")

    with ResultStore(out_dir / "runs.sqlite") as store:
        result = teach.run_teach(
            plan,
            store,
            backend=backend,
            workers=workers,
            address=address,
            compute=not report_only,
            on_progress=None if report_only else on_progress,
            on_trainer=None if report_only else (lambda name: quiet.note(f"trainer {name}")),
        )
    context = {
        "design": f"{runs} runs (seeds 0-{runs - 1}) per cell; see README.md beside this report",
        "criterion": "every state >= 95% optimal on the held-out images (the paper's)",
        "runs trained by this command": str(result.computed),
    }
    title = "Teaching study: what the trainer's feedback buys"
    if study in STUDY_OUT:
        title = "Teaching study: what the trainer's corrections buy (issue 30)"
        if study == "advice-voice":
            title += ", spoken through the voice pipeline"
        context["target"] = (
            "median feedbacks to convergence with corrections <= 1/2 of evaluative feedback "
            "alone's, one-sided Mann-Whitney p < 0.01"
        )
    report = write_teach_report(result.records, out_dir, context, runs, title)
    click.echo(f"wrote {report}")
