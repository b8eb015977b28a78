"""The teaching study: how much a person's feedback teaches, learner by learner, mode by mode.

A *cell* is one learner (:data:`voicereward.rl.teaching.LEARNERS`) in one task mode
(``reward="none"``: the person is the only teacher; ``"table1"``: the paper's reward is there
too) with one simulated trainer (:data:`TRAINERS`), one optimizer for the reward learner, one
feedback budget and one image condition; every cell has ``runs`` runs (seeds 0..runs-1).
Each run is stored under the hash of everything it depends on (the teaching configuration,
the person's model, the feedback source's fingerprint) in the experiments' SQLite store, at
once, so the study resumes where it stopped. The baseline of a mode with a reward is the
paper's DQN with no feedback (learner ``dqn``, budget 0).

The advice study (issue 30, :func:`advice_plan`, ``eval/results/teach-advice/``) adds cells
whose person gives a share of their criticism as corrections (``TeachCell.correction_share``,
:mod:`voicereward.rl.advice`), and a sanity cell whose corrections point away from the right
action (``advice_adversarial``). A cell without corrections has the key it always had.

The runs are independent and take seconds each where the person is the only teacher, so
they are trained one per process (local pool or Ray: :mod:`~voicereward.experiments.backends`)
rather than as batched ensembles.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from voicereward.errors import UserError
from voicereward.experiments.batch import worker_images
from voicereward.experiments.sources import FeedbackSource, build_feedback_source
from voicereward.experiments.store import ResultStore, RunRecord
from voicereward.rl.env import TableTaskConfig
from voicereward.rl.human import HumanModel, SimulatedHuman
from voicereward.rl.teaching import LEARNER_MIN_CONFIDENCE, TeachConfig


@dataclass(frozen=True)
class TeachTrainer:
    """A simulated person of the study: how they speak and how careful they are.

    :param name: the study's name for them
    :param kind: what their words are: ``oracle`` (exact +/-1) or ``voice`` (dataset phrases
        spoken by synthetic voices through the default pipeline)
    :param snr_db: voice: white noise at this SNR (None: clean)
    :param min_confidence: voice: the pipeline's gate (``"calibrated"``: the default one)
    :param consistency: share of feedbacks whose intended sign is right
    :param silence: share of the steps they could comment on that they leave silent
    """

    name: str
    kind: str = "oracle"
    snr_db: float | None = None
    min_confidence: str | float | None = None
    consistency: float = 1.0
    silence: float = 0.0

    def model(self) -> HumanModel:
        """The person's rates (reaction delays and utterance length: the defaults)."""
        return HumanModel(consistency=self.consistency, silence=self.silence)

    def source(self, compute: bool = True, corrections: bool = False) -> FeedbackSource:
        """Their words' values, computed once (voice: every clip, cached on disk; with
        ``corrections``, the correction clips too)."""
        speech: dict[str, Any] = {} if self.kind != "voice" else {"snr_db": self.snr_db}
        if self.kind == "voice":
            speech["min_confidence"] = self.min_confidence
            speech["corrections"] = corrections
        return build_feedback_source(self.kind, compute=compute, **speech)


TRAINERS: dict[str, TeachTrainer] = {
    t.name: t
    for t in (
        TeachTrainer("oracle"),
        TeachTrainer("careless", consistency=0.8, silence=0.3),
        TeachTrainer("voice", "voice", min_confidence="calibrated"),
        TeachTrainer("voice-10db", "voice", snr_db=10.0, min_confidence="calibrated"),
        TeachTrainer("voice-learner", "voice", min_confidence=LEARNER_MIN_CONFIDENCE),
        TeachTrainer(
            "voice-learner-10db", "voice", snr_db=10.0, min_confidence=LEARNER_MIN_CONFIDENCE
        ),
    )
}
"""The study's people: an exact one; one with 20% wrong signs who leaves 30% of the steps
silent (studies of real teachers saw about that much silence); the default voice pipeline
(calibrated gate), clean and at 10 dB SNR, with the pipeline's errors only; and the same
pipeline gated at the feedback learners' threshold
(:data:`~voicereward.rl.teaching.LEARNER_MIN_CONFIDENCE`, ``eval/results/teach-gate/``)."""

NONE_TRAINER = "none"
"""The trainer name of a baseline run (no feedback at all)."""

CORRECTING = "+corrections"
"""Added to a voice trainer's name for the source of a person who corrects
(:attr:`TeachCell.source_name`)."""


@dataclass(frozen=True)
class TeachCell:
    """One cell of the study (its runs differ only in their seed).

    :param correction_share: share of the person's criticism spoken as a correction
        (:class:`~voicereward.rl.human.HumanModel`; 0: evaluative feedback only)
    :param advice_adversarial: the corrections point away from the right action
    """

    learner: str
    mode: str
    trainer: str
    optimizer: str = "adam"
    budget: int = 150
    nuisance: float = 0.0
    correction_share: float = 0.0
    advice_adversarial: bool = False

    @property
    def name(self) -> str:
        who = "no feedback" if self.trainer == NONE_TRAINER else f"{self.trainer}, {self.budget}"
        name = (
            f"{self.learner} | reward={self.mode} | {who} | {self.optimizer} | "
            f"nuisance {self.nuisance:g}"
        )
        return name + self.advice_label(" | ")

    def advice_label(self, prefix: str = "") -> str:
        """``"corrections 50%"`` (and ``", misleading"``), or "" for evaluative feedback."""
        if not self.correction_share and not self.advice_adversarial:
            return ""
        misleading = ", misleading" if self.advice_adversarial else ""
        return f"{prefix}corrections {100 * self.correction_share:g}%{misleading}"

    @property
    def source_name(self) -> str:
        """The name of the feedback source its person speaks with: the trainer's, and
        ``"<trainer>+corrections"`` for a voice that corrects (its source also holds the
        spoken corrections: another fingerprint, which the evaluative cells do not take)."""
        trainer = TRAINERS.get(self.trainer)
        if self.correction_share > 0 and trainer is not None and trainer.kind == "voice":
            return self.trainer + CORRECTING
        return self.trainer

    def human_model(self) -> HumanModel | None:
        """The cell's person (None for a baseline that hears nobody)."""
        if self.trainer == NONE_TRAINER:
            return None
        return dataclasses.replace(
            TRAINERS[self.trainer].model(),
            correction_share=self.correction_share,
            advice_adversarial=self.advice_adversarial,
        )

    def config(self, seed: int, base: TeachConfig) -> TeachConfig:
        """The run of this cell with ``seed``: ``base`` with the cell's settings. In a mode
        with a reward the run stops at its first converged evaluation (only the steps to it
        are measured), after Table 3's 20,000 episodes at the latest."""
        task = TableTaskConfig(
            images=dataclasses.replace(base.task.images, nuisance=self.nuisance),
            reward_mode=self.mode,
        )
        return dataclasses.replace(
            base,
            learner=self.learner,
            optimizer=self.optimizer,
            feedback_budget=self.budget,
            seed=seed,
            task=task,
            stop_at_convergence=self.mode != "none" or base.stop_at_convergence,
        )


@dataclass(frozen=True)
class TeachPlan:
    """The study's cells, and its runs per cell."""

    cells: tuple[TeachCell, ...]
    runs: int = 30

    def runs_of(self, cell: TeachCell) -> list[int]:
        return list(range(self.runs))


def default_plan(
    runs: int = 30,
    optimizers: Sequence[str] = ("sgd", "adam", "adagrad"),
    budget: int = 150,
    noisy_budget: int = 250,
    reward_budget: int = 100,
) -> TeachPlan:
    """The committed study (``eval/results/teach/``):

    - ``reward="none"``, clean images (nuisance 0): TAMER and policy shaping with every
      trainer, ``budget`` feedbacks (``noisy_budget`` for the 10 dB voice), and the paper's
      DQN (``r + f``) with the exact trainer, for contrast;
    - ``reward="none"``, the paper-matched images (nuisance 0.2): both with the exact trainer,
      ``noisy_budget`` feedbacks;
    - ``reward="table1"``, nuisance 0.2, each optimizer: the baseline (no feedback) and both
      feedback learners (TAMER+RL, shaping with Q) with ``reward_budget`` exact feedbacks;
    - ``reward="table1"``, clean images, Adam: the same three.
    """
    cells = []
    for learner in ("tamer", "shaping"):
        for trainer in TRAINERS:
            b = noisy_budget if TRAINERS[trainer].snr_db is not None else budget
            cells.append(TeachCell(learner, "none", trainer, budget=b, nuisance=0.0))
    cells.append(TeachCell("dqn", "none", "oracle", budget=budget, nuisance=0.0))
    for learner in ("tamer", "shaping"):
        cells.append(TeachCell(learner, "none", "oracle", budget=noisy_budget, nuisance=0.2))
    for optimizer in optimizers:
        cells.append(TeachCell("dqn", "table1", NONE_TRAINER, optimizer, 0, 0.2))
        for learner in ("tamer", "shaping"):
            cells.append(TeachCell(learner, "table1", "oracle", optimizer, reward_budget, 0.2))
    # Table 1's reward on the clean images, where a hundred feedbacks can teach every state
    cells.append(TeachCell("dqn", "table1", NONE_TRAINER, "adam", 0, 0.0))
    for learner in ("tamer", "shaping"):
        cells.append(TeachCell(learner, "table1", "oracle", "adam", reward_budget, 0.0))
    return TeachPlan(tuple(cells), runs)


ADVICE_PLAN_SHARES = (0.0, 0.5, 1.0)
"""The advice study's shares of criticism spoken as corrections."""


def advice_plan(
    runs: int = 30, budget: int = 150, shares: Sequence[float] = ADVICE_PLAN_SHARES
) -> TeachPlan:
    """The advice study (``eval/results/teach-advice/``): the person as the only teacher
    (``reward="none"``), clean images, the exact trainer, ``budget`` feedbacks, policy
    shaping and TAMER, each with the share ``shares`` of criticism spoken as corrections
    (0: evaluative feedback alone, the issue-29 study's cell, with the same keys), and the
    sanity cell: every criticism a correction that points away from the right action."""
    cells = []
    for learner in ("shaping", "tamer"):
        for share in shares:
            cells.append(
                TeachCell(learner, "none", "oracle", budget=budget, correction_share=share)
            )
        cells.append(
            TeachCell(
                learner,
                "none",
                "oracle",
                budget=budget,
                correction_share=1.0,
                advice_adversarial=True,
            )
        )
    return TeachPlan(tuple(cells), runs)


ADVICE_VOICE_SHARES = (0.0, 1.0)
"""The spoken-advice study's shares of criticism spoken as corrections."""

ADVICE_VOICE_TRAINERS = ("voice", "voice-learner")
"""The spoken-advice study's people: the clean voice pipeline with the library's gate, and
with the feedback learners' (:data:`~voicereward.rl.teaching.LEARNER_MIN_CONFIDENCE`)."""


def advice_voice_plan(
    runs: int = 30,
    budget: int = 150,
    shares: Sequence[float] = ADVICE_VOICE_SHARES,
    trainers: Sequence[str] = ADVICE_VOICE_TRAINERS,
) -> TeachPlan:
    """The advice study spoken (``eval/results/teach-advice-voice/``): as
    :func:`advice_plan`, but the person speaks through the voice pipeline (clean, each of
    ``trainers``' gates), its corrections too, so the learner gets what the pipeline heard (a
    misheard direction, praise, or nothing where the gate abstains). Share 0 is the
    issue-29 study's clean-voice cell of that person (the same keys)."""
    cells = [
        TeachCell(learner, "none", trainer, budget=budget, correction_share=share)
        for trainer in trainers
        for learner in ("shaping", "tamer")
        for share in shares
    ]
    return TeachPlan(tuple(cells), runs)


HUMAN_FIELDS_ADDED = {"correction_share": 0.0, "advice_adversarial": False}
""":class:`HumanModel` fields added after runs were stored: left out of a run's key at their
default, so a run of a person without them keeps the key it had."""


def human_fields(model: HumanModel) -> dict[str, Any]:
    """A person's fields as a run key holds them (:data:`HUMAN_FIELDS_ADDED`)."""
    fields = asdict(model)
    for name, default in HUMAN_FIELDS_ADDED.items():
        if fields[name] == default:
            del fields[name]
    return fields


def run_key(config: TeachConfig, model: HumanModel | None, fingerprint: dict[str, Any]) -> str:
    """SHA-256 of everything a teaching run depends on."""
    fields = {
        "teach": asdict(config),
        "human": None if model is None else human_fields(model),
        "feedback_source": fingerprint,
    }
    canonical = json.dumps(fields, sort_keys=True, default=str)
    return hashlib.sha256(canonical.encode()).hexdigest()


@dataclass
class TeachJob:
    """Runs for one worker: their cells, seeds and keys, and the sources their people need."""

    runs: list[tuple[TeachCell, int, str]]
    base: TeachConfig
    sources: dict[str, FeedbackSource]
    code_fingerprint: str
    threads: int = 1


def train_teach_job(job: TeachJob, progress: Any = None) -> list[RunRecord]:
    """Train a job's runs one after another; one record each (the backends' work function)."""
    from voicereward.rl.teaching import teach

    records = []
    for cell, seed, key in job.runs:
        config = dataclasses.replace(cell.config(seed, job.base), torch_threads=job.threads)
        if cell.trainer == NONE_TRAINER:
            human = SimulatedHuman(HumanModel(), seed=seed)  # never heard: budget 0
        else:
            speak = job.sources[cell.source_name].trainer(seed)
            human = SimulatedHuman(cell.human_model(), speak, seed)
        result = teach(config, human, worker_images(config.task.images))
        summary = result.summary() | {"cell": cell.name, "cell_fields": asdict(cell)}
        records.append(
            RunRecord(
                key=key,
                optimizer=cell.optimizer,
                feedback=f"teach:{cell.learner}:{cell.mode}",
                trainer=cell.trainer,
                seed=seed,
                episodes=result.episodes,
                converged=result.converged,
                summary=summary,
                episode_losses=np.zeros(0, dtype=np.float32),
                code_fingerprint=job.code_fingerprint,
            )
        )
        if progress is not None:
            progress.put(1)
    return records


@dataclass
class TeachRun:
    """What :func:`run_teach` did: every cell's stored records, and how many it trained."""

    records: dict[TeachCell, list[RunRecord]] = field(default_factory=dict)
    computed: int = 0
    seconds: float = 0.0


def plan_keys(
    plan: TeachPlan, base: TeachConfig, sources: dict[str, FeedbackSource]
) -> dict[TeachCell, list[tuple[int, str]]]:
    """Each cell's (seed, key) pairs."""
    keyed = {}
    for cell in plan.cells:
        if cell.trainer == NONE_TRAINER:
            model, fingerprint = None, {"trainer": NONE_TRAINER}
        else:
            model, fingerprint = cell.human_model(), sources[cell.source_name].fingerprint
        keyed[cell] = [
            (seed, run_key(cell.config(seed, base), model, fingerprint))
            for seed in plan.runs_of(cell)
        ]
    return keyed


def build_sources(
    plan: TeachPlan, compute: bool = True, on_trainer: Callable[[str], None] | None = None
) -> dict[str, FeedbackSource]:
    """The feedback source of every trainer the plan uses (voice clips computed once).
    Reading only (``compute`` False), a voice trainer whose clips were never computed has
    no source: none of its runs can be stored."""
    from voicereward.experiments.clips import ClipsNotCached

    sources = {}
    for name in sorted({c.trainer for c in plan.cells} - {NONE_TRAINER}):
        if name not in TRAINERS:
            raise UserError(f"unknown trainer {name!r}; use one of {', '.join(TRAINERS)}")
    for name in sorted({c.source_name for c in plan.cells} - {NONE_TRAINER}):
        if on_trainer is not None:
            on_trainer(name)
        trainer, corrections = name.removesuffix(CORRECTING), name.endswith(CORRECTING)
        try:
            sources[name] = TRAINERS[trainer].source(compute, corrections)
        except ClipsNotCached:
            continue
    return sources


def run_teach(
    plan: TeachPlan,
    store: ResultStore,
    base: TeachConfig | None = None,
    backend: str = "local",
    workers: int | None = None,
    address: str | None = None,
    compute: bool = True,
    on_progress: Callable[[int, int], None] | None = None,
    on_trainer: Callable[[str], None] | None = None,
) -> TeachRun:
    """Train the plan's missing runs (unless ``compute`` is False) and return its records.

    :param plan: the cells and runs (:func:`default_plan`)
    :param store: where finished runs go, one transaction each
    :param base: settings every run shares (default :class:`TeachConfig`'s)
    :param backend: ``local`` (process pool) or ``ray``
    :param workers: processes (default: one per core)
    :param address: Ray cluster address
    :param compute: False: only read what is stored (a voice trainer whose clips were
        never computed then has no runs)
    :param on_progress: called with (runs done, runs in all)
    :param on_trainer: called with a trainer's name before its feedback is computed
    """
    import os

    from voicereward.experiments import backends
    from voicereward.experiments.fingerprint import training_code_fingerprint

    base = base or TeachConfig()
    started = time.perf_counter()
    sources = build_sources(plan, compute, on_trainer)
    heard = [c for c in plan.cells if c.trainer == NONE_TRAINER or c.source_name in sources]
    plan = TeachPlan(tuple(heard), plan.runs)
    keyed = plan_keys(plan, base, sources)
    stored = store.keys()
    todo = [(c, s, k) for c, pairs in keyed.items() for s, k in pairs if k not in stored]
    total = sum(len(p) for p in keyed.values())
    done = total - len(todo)
    if on_progress is not None:
        on_progress(done, total)
    if compute and todo:
        workers = workers or os.cpu_count() or 1

        # cheap cells first (the person as the only teacher on clean images, Adam's cells
        # with a reward, the harder images, then the optimizers whose baselines take longest),
        # so a study cut short still reports whole cells
        def cost(run: tuple[TeachCell, int, str]) -> tuple:
            cell = run[0]
            optimizer = {"adam": 0, "adagrad": 1, "sgd": 2}.get(cell.optimizer, 3)
            if cell.mode == "none":
                return (0 if cell.nuisance == 0 else 2, 0, cell.name, run[1])
            return (1 if optimizer == 0 else 3, optimizer, cell.name, run[1])

        todo.sort(key=cost)
        chunks = [todo[i::workers] for i in range(workers)]
        chunks = [c[j : j + 4] for c in chunks for j in range(0, len(c), 4)]
        code = training_code_fingerprint()
        jobs = [TeachJob(chunk, base, sources, code) for chunk in chunks if chunk]

        def on_records(records: list[RunRecord]) -> None:
            nonlocal done
            for record in records:
                store.add(record)
            done += len(records)
            if on_progress is not None:
                on_progress(done, total)

        def ignore(_: int) -> None:
            pass

        if backend == "local" and workers == 1:
            backends.run_in_process(jobs, on_records, ignore, work=train_teach_job)
        elif backend == "local":
            backends.run_local(jobs, workers, on_records, ignore, work=train_teach_job)
        elif backend == "ray":
            backends.run_ray(jobs, address, on_records, ignore, work=train_teach_job)
        else:
            raise UserError(
                f"unknown backend {backend!r}; use one of {', '.join(backends.BACKENDS)}"
            )
    result = TeachRun(computed=len(todo) if compute else 0)
    for cell, pairs in keyed.items():
        result.records[cell] = store.get([k for _, k in pairs])
    result.seconds = time.perf_counter() - started
    return result
