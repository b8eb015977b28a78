"""The experiment grid: planning, run keys, the store, resume after kill -9, report, CLI, Ray."""

import dataclasses
import json
import math
import os
import shutil
import signal
import sqlite3
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from voicereward.cli import main
from voicereward.errors import UserError
from voicereward.experiments import backends
from voicereward.experiments import run as experiment_run
from voicereward.experiments.grid import (
    EVAL_SPLITS,
    base_config,
    grid_keys,
    plan_grid,
    run_key,
    split_batches,
)
from voicereward.experiments.report import (
    claim_verdict,
    compare_consec,
    consec_vs_baseline,
    converged_at_thresholds,
    paper_converged,
    summarise,
    wilson_interval,
    write_report,
)
from voicereward.experiments.run import run_experiment
from voicereward.experiments.sources import build_feedback_source
from voicereward.experiments.store import ResultStore, RunRecord
from voicereward.rl.dqn import DQNConfig, train
from voicereward.rl.env import ImageConfig, TableTaskConfig, load_images

TINY = DQNConfig(task=TableTaskConfig(images=ImageConfig(train_per_class=6, test_per_class=4)))
ORACLE = build_feedback_source("oracle")


def record(optimizer="adam", feedback="none", seed=0, converged=True, key=None) -> RunRecord:
    """A stored run as a test fixture (not trained)."""
    return RunRecord(
        key=key or f"{optimizer}-{feedback}-{seed}",
        optimizer=optimizer,
        feedback=feedback,
        trainer="oracle",
        seed=seed,
        episodes=4,
        converged=converged,
        summary={"per_state_accuracy": {"keep": 1.0}, "feedback_given": 0, "steps": 9},
        episode_losses=np.array([0.5, 0.4, np.nan, 0.1], dtype=np.float32),
        code_fingerprint="abc",
    )


# --- the grid ---------------------------------------------------------------------------------


def test_the_default_grid_is_the_papers_300_runs():
    specs = plan_grid()
    assert len(specs) == 300
    settings = {s.setting for s in specs}
    assert ("adagrad", "prdc") not in settings and ("adadelta", "prdc") not in settings
    assert len(settings) == 10
    assert {s.seed for s in specs} == set(range(30))
    assert {s.trainer for s in specs if s.feedback == "none"} == {"none"}


def test_the_grid_can_be_narrowed_and_bad_names_are_user_errors():
    specs = plan_grid(3, 100, ["adagrad"], ["consec", "prdc"], "text")
    assert [(s.optimizer, s.feedback, s.seed, s.trainer) for s in specs] == [
        ("adagrad", "consec", i, "text") for i in range(3)
    ]
    with pytest.raises(UserError, match="unknown optimizer"):
        plan_grid(optimizers=["rmsprop"])
    with pytest.raises(UserError, match="no setting"):
        plan_grid(optimizers=["adagrad"], feedbacks=["prdc"])


def test_run_keys_change_with_any_part_of_the_configuration():
    base = DQNConfig()
    key = run_key(base, {"trainer": "oracle"})
    assert key == run_key(DQNConfig(), {"trainer": "oracle"})
    others = [
        run_key(DQNConfig(seed=1), {"trainer": "oracle"}),
        run_key(DQNConfig(episodes=2000), {"trainer": "oracle"}),
        run_key(DQNConfig(task=TINY.task), {"trainer": "oracle"}),
        run_key(base, {"trainer": "voice", "pipeline_code": "x"}),
    ]
    assert len({key, *others}) == 5


def test_baseline_runs_are_shared_between_trainer_kinds():
    voice = plan_grid(1, 10, ["sgd"], ["none", "consec"], "voice")
    text = plan_grid(1, 10, ["sgd"], ["none", "consec"], "text")
    voice_keys = grid_keys(voice, TINY, {"trainer": "voice"})
    text_keys = grid_keys(text, TINY, {"trainer": "text"})
    assert voice_keys[0] == text_keys[0] and voice_keys[1] != text_keys[1]


def test_batches_hold_one_optimizer_and_keep_every_worker_busy():
    specs = plan_grid(5, 10, ["sgd", "adam"], ["none", "consec"])
    batches = split_batches(specs, batch_size=4, workers=2)
    assert sorted(map(repr, (s for b in batches for s in b))) == sorted(map(repr, specs))
    assert all(len({s.optimizer for s in b}) == 1 and len(b) <= 4 for b in batches)
    assert len(split_batches(plan_grid(2, 10, ["sgd"], ["none"]), 32, workers=2)) == 2


@pytest.mark.parametrize(
    ("cores", "workers", "processes", "threads"), [(2, None, 1, 2), (8, None, 4, 2), (8, 8, 8, 1)]
)
def test_by_default_each_optimizer_trains_as_one_ensemble_on_two_threads_per_process(
    tmp_path, monkeypatch, cores, workers, processes, threads
):
    # What the default layout hands out, without training: processes and threads per core,
    # and the paper's 90 runs of one optimizer in one ensemble.
    seen = {}
    monkeypatch.setattr(experiment_run.os, "cpu_count", lambda: cores)
    monkeypatch.setattr(
        backends,
        "run_local",
        lambda jobs, workers, *_: seen.update(jobs=jobs, processes=workers),
    )
    monkeypatch.setattr(
        backends, "run_in_process", lambda jobs, *_: seen.update(jobs=jobs, processes=1)
    )
    specs = plan_grid(30, 10, ["sgd"], ["none", "consec", "prdc"])
    with ResultStore(tmp_path / "runs.sqlite") as store:
        run_experiment(specs, store, TINY, workers=workers, source=ORACLE)
    assert seen["processes"] == processes
    assert {job.threads for job in seen["jobs"]} == {threads}
    sizes = [len(job.specs) for job in seen["jobs"]]
    assert sum(sizes) == 90
    if processes == 1:
        assert sizes == [90]


# --- the store --------------------------------------------------------------------------------


def test_the_store_keeps_runs_across_connections_and_never_overwrites(tmp_path):
    with ResultStore(tmp_path / "runs.sqlite") as store:
        assert store.add(record(key="a", converged=True))
        assert not store.add(record(key="a", converged=False))  # same key: kept as it was
        store.add(record(key="b", seed=1))
    with ResultStore(tmp_path / "runs.sqlite") as store:
        assert store.keys() == {"a", "b"}
        (a,) = store.get(["a", "missing"])
        assert a.converged and a.seed == 0
        np.testing.assert_array_equal(a.episode_losses, record().episode_losses)
        assert [r.key for r in store.get(["b", "a"])] == ["b", "a"]


def test_the_store_has_a_column_per_record_field_and_reads_the_committed_database(tmp_path):
    with ResultStore(tmp_path / "new.sqlite") as store:
        store.add(record())
    with sqlite3.connect(tmp_path / "new.sqlite") as connection:
        columns = [row[1] for row in connection.execute("PRAGMA table_info(runs)")]
    assert columns == [field.name for field in dataclasses.fields(RunRecord)]
    # a database written before: its runs read back as the run files committed beside it
    committed = Path(__file__).parents[1] / "eval" / "results" / "runs3-episodes2000"
    shutil.copy(committed / "runs.sqlite", tmp_path / "old.sqlite")  # opening it writes a WAL
    with ResultStore(tmp_path / "old.sqlite") as store:
        stored = {r.key: r for r in store.get(sorted(store.keys()))}
    files = [json.loads(path.read_text()) for path in sorted((committed / "runs").glob("*.json"))]
    assert len(files) == len(stored) == 30
    for run in files:
        assert json.loads(json.dumps(stored[run["key"]].to_json())) == run
        losses = stored[run["key"]].episode_losses
        assert losses.dtype == np.float32 and len(losses) == run["episodes"]


def test_experiment_results_are_the_runs_of_dqn_train_and_are_reused(tmp_path):
    specs = plan_grid(2, 12, ["sgd"], ["none", "consec"], "oracle")
    with ResultStore(tmp_path / "runs.sqlite") as store:
        first = run_experiment(specs, store, TINY, workers=1, source=ORACLE)
        assert (first.computed, first.reused) == (4, 0)
        again = run_experiment(specs, store, TINY, workers=1, source=ORACLE)
        assert (again.computed, again.reused) == (0, 4)
        # Another configuration (13 episodes) finds none of them: results are never mixed.
        longer = plan_grid(2, 13, ["sgd"], ["none", "consec"], "oracle")
        assert store.get(grid_keys(longer, TINY, ORACLE.fingerprint)) == []
    images = load_images(TINY.task.images)
    for spec, stored in zip(specs, first.records, strict=True):
        alone = train(spec.config(TINY), ORACLE.trainer(spec.seed), images=images)
        assert stored.summary["steps"] == alone.steps
        assert stored.converged == alone.converged


_GRID_SCRIPT = """
import sys
from voicereward.rl.dqn import DQNConfig
from voicereward.rl.env import ImageConfig, TableTaskConfig
from voicereward.experiments.store import ResultStore
from voicereward.experiments import build_feedback_source, plan_grid, run_experiment

if __name__ == "__main__":  # the local backend spawns its workers
    images = ImageConfig(train_per_class=6, test_per_class=4)
    specs = plan_grid(4, int(sys.argv[2]), ["sgd"], ["none", "consec"], "oracle")
    base = DQNConfig(task=TableTaskConfig(images=images))
    run = run_experiment(specs, ResultStore(sys.argv[1]), base, workers=1, batch_size=1,
                         source=build_feedback_source("oracle"))
    print(run.computed, run.reused)
"""


def test_a_grid_killed_with_sigkill_resumes_without_recomputing_or_losing_runs(tmp_path):
    db = tmp_path / "runs.sqlite"
    script = tmp_path / "grid.py"
    script.write_text(textwrap.dedent(_GRID_SCRIPT))
    episodes = "40"
    process = subprocess.Popen(
        [sys.executable, str(script), str(db), episodes], start_new_session=True
    )
    stored_before = 0
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and process.poll() is None:
        time.sleep(0.3)
        if db.exists():
            with sqlite3.connect(db) as connection:
                try:
                    stored_before = connection.execute("SELECT COUNT(*) FROM runs").fetchone()[0]
                except sqlite3.OperationalError:  # the file exists, its table not yet
                    continue
            if stored_before >= 2:  # at least one run (two verdicts each)
                break
    os.killpg(process.pid, signal.SIGKILL)  # the grid and its pool workers, mid-grid
    process.wait()
    assert 2 <= stored_before < 16, "the kill should land mid-grid"
    with ResultStore(db) as store:
        survivors = {r.key: r.finished_at for r in store.get(sorted(store.keys()))}
    assert len(survivors) >= stored_before and len(survivors) % 2 == 0  # no half-stored run

    finished = subprocess.run(
        [sys.executable, str(script), str(db), episodes],
        capture_output=True,
        text=True,
        timeout=400,
        check=True,
    )
    computed, reused = map(int, finished.stdout.split())
    assert reused == len(survivors) // 2 and computed + reused == 8
    with ResultStore(db) as store:
        after = {r.key: r.finished_at for r in store.get(sorted(store.keys()))}
    assert len(after) == 16
    assert all(after[key] == at for key, at in survivors.items())  # not recomputed


# --- the report -------------------------------------------------------------------------------


def wilson_by_formula(converged: int, runs: int) -> tuple[float, float]:
    """The 95% Wilson score interval by its closed form (not the project's function)."""
    z, rate = 1.959964, converged / runs
    centre = (rate + z * z / (2 * runs)) / (1 + z * z / runs)
    half = z * math.sqrt(rate * (1 - rate) / runs + z * z / (4 * runs * runs)) / (1 + z * z / runs)
    return centre - half, centre + half


def test_statistics_match_known_values():
    # Wilson by its formula; Fisher one-sided by the hypergeometric tail, computed here.
    assert wilson_interval(24, 30) == pytest.approx(wilson_by_formula(24, 30), abs=1e-6)
    assert paper_converged(96) == 29 and paper_converged(86) == 26 and paper_converged(43) == 13
    tail = (math.comb(51, 29) * math.comb(9, 1) + math.comb(51, 30)) / math.comb(60, 30)
    p = consec_vs_baseline((29, 30), (22, 30))
    assert p["p_greater"] == pytest.approx(tail, rel=1e-9)
    assert p["p_less"] > 0.99 and tail < p["p_two_sided"] <= 2 * tail


def test_the_claim_verdict_follows_the_evidence():
    def comparison(optimizer, consec, baseline, runs=30):
        records = [record(optimizer, "consec", i, i < consec) for i in range(runs)]
        records += [record(optimizer, "none", i, i < baseline) for i in range(runs)]
        return compare_consec(summarise(records))

    every = [comparison(o, 29, 15) for o in ("sgd", "adam", "adagrad", "adadelta")]
    assert claim_verdict(sum(every, [])).startswith("**confirmed**")
    assert claim_verdict(every[0] + every[1]).startswith("**confirmed for sgd, adam only**")
    assert claim_verdict(comparison("sgd", 29, 15) + comparison("adam", 24, 22)).startswith(
        "**not confirmed**"
    )
    assert claim_verdict(comparison("sgd", 5, 25)).startswith("**refuted**")


def test_the_report_writes_tables_figures_and_per_run_json(tmp_path):
    records = [record("sgd", "none", i, converged=i % 2 == 0) for i in range(4)]
    records += [record("sgd", "consec", i, converged=i < 3) for i in range(4)]  # asymmetric CI
    path = write_report(records, tmp_path, {"trainer": "oracle"}, missing=1)
    text = path.read_text()
    (low2, high2), (low3, high3) = wilson_by_formula(2, 4), wilson_by_formula(3, 4)
    # ours (with its interval) beside the paper's, in Table 4 and in Table 5
    none_cell = f"**50%** 2/4 ({100 * low2:.0f}-{100 * high2:.0f}%) | 80%"
    consec_cell = f"**75%** 3/4 ({100 * low3:.0f}-{100 * high3:.0f}%) | 86%"
    assert f"| sgd | {none_cell} | {consec_cell} | not run | 80% |" in text
    assert f"| sgd | {none_cell} | {consec_cell} |\n" in text
    assert "1 missing" in text and "Fisher" in text
    assert (tmp_path / "loss_sgd.png").stat().st_size > 0
    assert (tmp_path / "loss_sgd_consec.png").exists()
    assert len(list((tmp_path / "runs").glob("*.json"))) == 8
    settings = json.loads((tmp_path / "settings.json").read_text())["settings"]
    none, consec = settings
    assert none["ci95"] == pytest.approx(wilson_by_formula(2, 4), abs=1e-6)
    assert consec["ci95"] == pytest.approx(wilson_by_formula(3, 4), abs=1e-6)
    assert none | {"ci95": None} == {
        "optimizer": "sgd",
        "feedback": "none",
        "runs": 4,
        "converged": 2,
        "rate": 0.5,
        "ci95": None,
        "paper_rate": 0.8,
    }
    assert (consec["converged"], consec["rate"], consec["paper_rate"]) == (3, 0.75, 0.86)


def test_threshold_sensitivity_counts_runs_by_their_worst_state(tmp_path):
    runs = [record("sgd", "none", seed) for seed in range(3)]
    for run, worst in zip(runs, (0.82, 0.93, 0.99), strict=True):
        run.summary["per_state_accuracy"] = {"keep": 1.0, "up": worst}
    counts = converged_at_thresholds(runs, thresholds=(0.8, 0.9, 0.95, 0.99))
    assert counts == {("sgd", "none"): [3, 2, 1, 1]}
    text = write_report(runs, tmp_path, {"trainer": "oracle"}).read_text()
    assert "## Sensitivity to the convergence threshold" in text
    assert "| sgd Baseline | 3 | 3 | 2 | 2 | 1 | 1 |" in text  # 80, 85, 90, 95, 99%


# --- the command and the Ray backend ------------------------------------------------------------


def test_cli_experiment_trains_reports_and_prints_json(tmp_path):
    out = tmp_path / "exp"
    args = [
        "experiment",
        "--runs",
        "1",
        "--episodes",
        "5",
        "--optimizers",
        "adagrad",
        "--trainer",
        "oracle",
        "--out",
        str(out),
        "--workers",
        "1",
        "--json",
    ]
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 0, result.output
    settings = json.loads(result.output)["settings"]
    assert [(s["optimizer"], s["feedback"], s["runs"]) for s in settings] == [
        ("adagrad", "none", 1),
        ("adagrad", "consec", 1),
    ]
    assert (out / "report.md").exists()
    again = CliRunner().invoke(main, [*args[:-1], "--report-only"])
    assert again.exit_code == 0
    for setting, paper in zip(settings, ("43%", "56%"), strict=True):
        converged = setting["converged"]
        low, high = wilson_by_formula(converged, 1)
        assert (
            f"adagrad {setting['feedback']:>6}: {converged}/1 converged ({converged:.0%}, "
            f"95% CI {low:.0%}-{high:.0%}; paper {paper})"
        ) in again.output
    bad = CliRunner().invoke(main, ["experiment", "--optimizers", "adagrad", "--feedback", "prdc"])
    assert bad.exit_code == 2 and "no setting" in bad.output


def test_ray_backend_gives_the_same_runs(tmp_path):
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        specs = plan_grid(2, 10, ["adam"], ["none"], "oracle")
        with ResultStore(tmp_path / "ray.sqlite") as store:
            on_ray = run_experiment(specs, store, TINY, backend="ray", source=ORACLE)
        with ResultStore(tmp_path / "local.sqlite") as store:
            local = run_experiment(specs, store, TINY, workers=1, source=ORACLE)
    finally:
        ray.shutdown()
    assert on_ray.computed == 2
    assert [r.summary["steps"] for r in on_ray.records] == [
        r.summary["steps"] for r in local.records
    ]


# --- the task's conditions --------------------------------------------------------------------


def test_runs_that_differ_only_in_nuisance_or_eval_split_never_share_a_stored_result(tmp_path):
    clean = base_config(0.0, None, 6, 4)
    noisy = base_config(1.0, None, 6, 4)
    specs = plan_grid(1, 10, ["adam"], ["none"], "oracle")
    keys = {
        (name, split): grid_keys(specs, base, ORACLE.fingerprint, split)[0]
        for name, base in [("clean", clean), ("noisy", noisy)]
        for split in EVAL_SPLITS
    }
    assert len(set(keys.values())) == 4
    with ResultStore(tmp_path / "runs.sqlite") as store:
        first = run_experiment(specs, store, clean, workers=1, source=ORACLE)
        assert first.computed == 1 and len(store.keys()) == 2  # one training, two verdicts
        on_train = run_experiment(specs, store, clean, workers=1, source=ORACLE, eval_split="train")
        assert on_train.computed == 0  # the other split's verdict was stored with the training
        other = run_experiment(specs, store, noisy, workers=1, source=ORACLE)
        assert other.computed == 1 and len(store.keys()) == 4
        (test_record,), (train_record,) = first.records, on_train.records
    assert test_record.key != train_record.key
    accuracy = test_record.summary["accuracy_by_split"]
    assert accuracy == train_record.summary["accuracy_by_split"]
    for record, split in [(test_record, "test"), (train_record, "train")]:
        assert record.summary["eval_split"] == split
        assert record.summary["per_state_accuracy"] == accuracy[split]
        assert record.converged == all(v >= 0.95 for v in accuracy[split].values())
    images = load_images(clean.task.images)
    alone = train(specs[0].config(clean), images=images)
    assert accuracy["test"] == alone.per_state_accuracy


def test_the_threshold_and_speech_conditions_are_part_of_the_key():
    base = base_config(None, None, 6, 4)
    key = run_key(base, ORACLE.fingerprint)
    assert run_key(base_config(None, None, 6, 4, threshold=0.9), ORACLE.fingerprint) != key
    flipped = build_feedback_source("oracle", flip_fraction=0.1)
    assert run_key(base, flipped.fingerprint) != key
    # The default conditions keep the keys stores were made with before they were options.
    assert base_config() == DQNConfig()
    assert build_feedback_source("oracle", flip_fraction=0.0).fingerprint == ORACLE.fingerprint
    with pytest.raises(UserError, match="speech conditions"):
        build_feedback_source("oracle", snr_db=10.0)
    with pytest.raises(UserError, match="--nuisance"):
        base_config(0.1, "/some/folder")


def test_the_calibrated_gate_is_keyed_by_the_calibrator_file(tmp_path, monkeypatch):
    from voicereward.experiments.sources import _pipeline_config
    from voicereward.reward import calibration

    ungated = _pipeline_config("voice", snr_db=10.0)
    gated = _pipeline_config("voice", snr_db=10.0, min_confidence="calibrated")
    assert gated["min_confidence"] == "calibrated" and "calibrator" not in ungated
    refit = tmp_path / "calibrator.json"
    refit.write_text(calibration.CALIBRATOR_PATH.read_text() + " ")
    monkeypatch.setattr(calibration, "CALIBRATOR_PATH", refit)
    # a refit calibrator gives other clip values: another clip cache and other run keys
    assert _pipeline_config("voice", 10.0, "calibrated")["calibrator"] != gated["calibrator"]
    with pytest.raises(UserError, match="'calibrated'"):
        _pipeline_config("voice", 10.0, "strict")
    result = CliRunner().invoke(main, ["experiment", "--min-confidence", "high", "--runs", "1"])
    assert result.exit_code == 2 and "'calibrated'" in result.output


def test_runs_count_the_wrong_sign_feedbacks_their_trainer_gave(tmp_path):
    specs = plan_grid(2, 12, ["sgd"], ["consec"], "oracle")
    for fraction in (0.0, 1.0):
        source = build_feedback_source("oracle", flip_fraction=fraction)
        with ResultStore(tmp_path / "runs.sqlite") as store:
            run = run_experiment(specs, store, TINY, workers=1, source=source)
        for record in run.records:
            signs, given = record.summary["feedback_signs"], record.summary["feedback_given"]
            assert given == 12 and signs["none"] == signs["zero"] == 0
            assert signs["wrong_sign"] == (given if fraction else 0)
            assert signs["right_sign"] == given - signs["wrong_sign"]
