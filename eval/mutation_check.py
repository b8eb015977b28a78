"""Mutation check: do the tests notice small, plausible bugs?

Each mutation below is one textual change to one source file (a constant off by a factor, a
check removed, a class swapped, two bounds swapped) with the test files that claim to cover
that behaviour. For each mutation, alone, on a copy of the tree (the tracked and untracked,
not ignored, files of this checkout), the script applies the change, runs
``pytest -x -q`` on the named tests with the copy first on ``PYTHONPATH``, and reports:

- ``killed``: the tests failed (they notice the bug);
- ``SURVIVED``: they passed (a gap: the bug would land unnoticed);
- ``stale``: the mutation's text no longer occurs exactly once in its file (the code moved:
  update the list);
- ``timeout``: the tests ran past ``--timeout`` (counted as not killed).

Before the mutations, each set of named tests is run once on the unmutated copy: a kill only
means something if they pass without it. The source tree itself is never modified.

Run (from the repository root, with the project's environment)::

    nice -n 19 python eval/mutation_check.py [--only SUBSTRING] [--timeout 900] [--list]

It prints a markdown table and exits 1 when any mutation survived, was stale or timed out.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


@dataclass(frozen=True)
class Mutation:
    """One change: ``old`` (occurring exactly once in ``file``) becomes ``new``.

    :param name: what the bug is, in words
    :param file: the source file, relative to the repository root
    :param old: the text replaced (must occur exactly once)
    :param new: its replacement
    :param tests: pytest arguments (files, node ids, ``-k`` expressions) that should fail with
        the bug
    """

    name: str
    file: str
    old: str
    new: str
    tests: tuple[str, ...]


TRAIN_OPTIMIZER = (
    "optimizer = make_optimizer(config.optimizer, q_network.parameters(), config.learning_rate)"
)

# The report's tests without the two that start subprocesses or a Ray cluster (minutes, and
# they never touch the report or the command's printing).
REPORT_TESTS = ("tests/test_experiments.py", "-k", "not sigkill and not ray")

MUTATIONS = (
    # --- the live server's upload cap ---
    Mutation(
        "default upload cap 4 MB -> 40 MB",
        "voicereward/live/server.py",
        "MAX_UPLOAD_BYTES = 4_000_000",
        "MAX_UPLOAD_BYTES = 40_000_000",
        ("tests/test_live_limits.py",),
    ),
    Mutation(
        "default upload cap 4 MB -> 400 kB",
        "voicereward/live/server.py",
        "MAX_UPLOAD_BYTES = 4_000_000",
        "MAX_UPLOAD_BYTES = 400_000",
        ("tests/test_live_limits.py",),
    ),
    Mutation(
        "Content-Length pre-check removed (an oversized upload is read, then refused)",
        "voicereward/live/server.py",
        "if declared is not None and declared.isdigit() and int(declared) > limit:",
        "if False:",
        ("tests/test_live_limits.py",),
    ),
    # --- the DQN's optimizers ---
    Mutation(
        'make_optimizer("adagrad") builds Adam',
        "voicereward/rl/dqn.py",
        "return torch.optim.Adagrad(parameters, lr=learning_rate, fused=True)",
        "return torch.optim.Adam(parameters, lr=learning_rate, fused=True)",
        ("tests/test_dqn.py",),
    ),
    Mutation(
        "make_optimizer ignores the learning rate (SGD at 0.01)",
        "voicereward/rl/dqn.py",
        "return torch.optim.SGD(parameters, lr=learning_rate, fused=True)",
        "return torch.optim.SGD(parameters, lr=0.01, fused=True)",
        ("tests/test_dqn.py",),
    ),
    Mutation(
        "train() always uses Adam",
        "voicereward/rl/dqn.py",
        TRAIN_OPTIMIZER,
        'optimizer = make_optimizer("adam", q_network.parameters(), config.learning_rate)',
        ("tests/test_dqn.py",),
    ),
    Mutation(
        "train() ignores the configured learning rate",
        "voicereward/rl/dqn.py",
        TRAIN_OPTIMIZER,
        "optimizer = make_optimizer(config.optimizer, q_network.parameters(), 0.001)",
        ("tests/test_dqn.py",),
    ),
    Mutation(
        "convergence needs more than the threshold (>= becomes >)",
        "voicereward/rl/evaluation.py",
        "return all(value >= threshold for value in accuracy.values())",
        "return all(value > threshold for value in accuracy.values())",
        ("tests/test_dqn.py",),
    ),
    # --- the experiment report ---
    Mutation(
        "the report's 95% interval bounds swapped",
        "voicereward/experiments/report.py",
        "            low, high = cell.ci95\n            row += [",
        "            high, low = cell.ci95\n            row += [",
        REPORT_TESTS,
    ),
    Mutation(
        "settings.json's ci95 is [0, 1]",
        "voicereward/experiments/report.py",
        '"ci95": list(s.ci95),',
        '"ci95": [0.0, 1.0],',
        REPORT_TESTS,
    ),
    Mutation(
        "the Wilson interval at 90% instead of 95%",
        "voicereward/experiments/report.py",
        'proportion_ci(0.95, method="wilson")',
        'proportion_ci(0.90, method="wilson")',
        REPORT_TESTS,
    ),
    Mutation(
        "`experiment` prints the interval bounds swapped",
        "voicereward/cli/experiment.py",
        "        low, high = cell.ci95\n        paper =",
        "        high, low = cell.ci95\n        paper =",
        REPORT_TESTS,
    ),
    # --- the dataset's balance (only the quota test is run: it must catch it by itself) ---
    Mutation(
        "AFINN per-label quota 13 -> 12",
        "voicereward/corpora.py",
        "AFINN_PER_LABEL = 13",
        "AFINN_PER_LABEL = 12",
        ("tests/test_corpora.py::test_dataset_has_50_per_label_from_all_three_sources",),
    ),
    Mutation(
        "classroom per-label quota 25 -> 24",
        "voicereward/corpora.py",
        "CLASSROOM_PER_LABEL = 25",
        "CLASSROOM_PER_LABEL = 24",
        ("tests/test_corpora.py::test_dataset_has_50_per_label_from_all_three_sources",),
    ),
    # --- the reward ---
    Mutation(
        "the reward is not scaled",
        "voicereward/reward/pipeline.py",
        "reward=None if reason is not None else self.scale * score,",
        "reward=None if reason is not None else score,",
        ("tests/test_reward.py",),
    ),
    Mutation(
        "the ASR-confidence gate (no calibrator) lets low confidence through",
        "voicereward/reward/pipeline.py",
        "and asr_confidence < self.min_confidence",
        "and asr_confidence < 0.0",
        ("tests/test_reward.py",),
    ),
    Mutation(
        "the calibrated gate lets low-confidence transcripts through",
        "voicereward/reward/pipeline.py",
        "if confidence < self.min_confidence:",
        "if confidence < 0.0:",
        ("tests/test_abstention.py",),
    ),
    # --- the sentence encoders' fast inference path ---
    Mutation(
        "the lean BERT forward ignores padding",
        "voicereward/language/bert_inference.py",
        "context = F.scaled_dot_product_attention(q, k, v, attn_mask=mask)",
        "context = F.scaled_dot_product_attention(q, k, v)",
        ("tests/test_bert_inference.py",),
    ),
    Mutation(
        "the lean BERT forward uses the tanh approximation of GELU",
        "voicereward/language/bert_inference.py",
        "middle = F.gelu(torch.addmm(mid_b, hidden, mid_w))",
        'middle = F.gelu(torch.addmm(mid_b, hidden, mid_w), approximate="tanh")',
        ("tests/test_bert_inference.py",),
    ),
    Mutation(
        "input-major storage loses the transpose (weights scrambled)",
        "voicereward/language/fast_linear.py",
        "layer.weight.data = storage.view(layer.in_features, layer.out_features).T",
        "layer.weight.data = storage.view(layer.out_features, layer.in_features)",
        ("tests/test_fast_linear.py",),
    ),
    Mutation(
        "the student drops its top fine-tuned layer",
        "voicereward/language/student.py",
        "depth = trained[-1] + 1",
        "depth = trained[-1]",
        ("tests/test_sentiment_student.py", "-k", "shallower or committed_accuracies"),
    ),
    # --- the llm backend's joint prompt pass ---
    Mutation(
        "left-padded prompts start at the padding's position, not at 0",
        "voicereward/language/llm.py",
        "positions = (mask.cumsum(dim=1) - 1).clamp(min=0)",
        "positions = torch.arange(width).expand(len(prompts), -1)",
        ("tests/test_llm_sentiment.py", "-k", "cached"),
    ),
    Mutation(
        "texts attend to the prompts' left padding",
        "voicereward/language/llm.py",
        "[self._prefix_mask.repeat_interleave(n, dim=0), real.repeat(len(lengths), 1)]",
        "[torch.ones_like(self._prefix_mask).repeat_interleave(n, dim=0), "
        "real.repeat(len(lengths), 1)]",
        ("tests/test_llm_sentiment.py", "-k", "cached"),
    ),
    Mutation(
        "the fitted label offsets are ignored",
        "voicereward/language/llm.py",
        "(raw.clamp_min(1e-12).log() + self.label_offsets[:, None, :]).softmax(2)",
        "raw.clamp_min(1e-12).log().softmax(2)",
        ("tests/test_llm_prompts.py", "-k", "offsets_replace"),
    ),
)


def tree_files(root: Path) -> list[str]:
    """The checkout's tracked and untracked-but-not-ignored files (what a commit would see)."""
    listed = subprocess.run(
        ["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
        cwd=root,
        capture_output=True,
        check=True,
    ).stdout
    names = [name for name in listed.decode().split("\0") if name]
    return [name for name in names if (root / name).is_symlink() or (root / name).is_file()]


def copy_tree(root: Path, dest: Path) -> None:
    for name in tree_files(root):
        source, target = root / name, dest / name
        target.parent.mkdir(parents=True, exist_ok=True)
        if source.is_symlink():  # e.g. voicereward/_corpora -> ../corpora: keep it a link
            target.symlink_to(os.readlink(source))
        else:
            shutil.copy2(source, target)


def run_tests(copy: Path, tests: tuple[str, ...], timeout: float) -> tuple[str, float, str]:
    """``pytest -x -q`` on ``tests`` in ``copy``: ("passed" | "failed" | "timeout", seconds,
    the first failing test's summary line, else the output's last lines)."""
    env = os.environ | {
        "PYTHONPATH": str(copy),
        "PYTHONDONTWRITEBYTECODE": "1",  # a mutated file must never meet a stale .pyc
        "HF_HUB_OFFLINE": "1",
        "TRANSFORMERS_OFFLINE": "1",
    }
    command = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", *tests]
    start = time.monotonic()
    try:
        done = subprocess.run(
            command, cwd=copy, env=env, capture_output=True, text=True, timeout=timeout
        )
    except subprocess.TimeoutExpired:
        return "timeout", time.monotonic() - start, ""
    lines = (done.stdout + done.stderr).strip().splitlines()
    failed = [line for line in lines if line.startswith(("FAILED ", "ERROR "))]
    tail = failed[0] if failed else "\n".join(lines[-3:])
    return ("passed" if done.returncode == 0 else "failed"), time.monotonic() - start, tail


def check(mutations: tuple[Mutation, ...], timeout: float) -> list[dict]:
    """Apply each mutation alone to a copy of the tree and run its tests."""
    rows = []
    with tempfile.TemporaryDirectory(prefix="mutation-check-") as folder:
        copy = Path(folder)
        copy_tree(ROOT, copy)
        for tests in dict.fromkeys(m.tests for m in mutations):
            status, seconds, tail = run_tests(copy, tests, timeout)
            print(f"baseline {' '.join(tests)}: {status} in {seconds:.0f} s", flush=True)
            if status != "passed":
                raise SystemExit(
                    f"without any mutation these tests {status}; fix that first\n{tail}"
                )
        for mutation in mutations:
            path = copy / mutation.file
            original = path.read_text(encoding="utf-8")
            if original.count(mutation.old) != 1:
                rows.append({"mutation": mutation, "result": "stale", "seconds": 0.0, "by": ""})
                continue
            path.write_text(original.replace(mutation.old, mutation.new), encoding="utf-8")
            try:
                status, seconds, tail = run_tests(copy, mutation.tests, timeout)
            finally:
                path.write_text(original, encoding="utf-8")
            result = {"failed": "killed", "passed": "SURVIVED", "timeout": "timeout"}[status]
            caught_by = ""
            if result == "killed" and tail.startswith(("FAILED ", "ERROR ")):
                caught_by = tail.split(" - ")[0].split(" ", 1)[1]
            rows.append(
                {"mutation": mutation, "result": result, "seconds": seconds, "by": caught_by}
            )
            print(f"{result:>8} {seconds:6.0f} s  {mutation.name}  {caught_by}", flush=True)
    return rows


def table(rows: list[dict]) -> str:
    lines = ["| mutation | file | tests run | result | first failing test | s |"]
    lines.append("|---|---|---|---|---|---|")
    for row in rows:
        m = row["mutation"]
        tests = "`" + " ".join(t.removeprefix("tests/") for t in m.tests) + "`"
        lines.append(
            f"| {m.name} | `{m.file}` | {tests} | **{row['result']}** | "
            f"{row['by'].split('::')[-1] or '-'} | {row['seconds']:.0f} |"
        )
    killed = sum(row["result"] == "killed" for row in rows)
    lines.append(f"\n{killed} of {len(rows)} mutations killed.")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", help="run only the mutations whose name contains this")
    parser.add_argument("--timeout", type=float, default=900.0, help="seconds per test run")
    parser.add_argument("--list", action="store_true", help="list the mutations and exit")
    args = parser.parse_args()
    chosen = tuple(m for m in MUTATIONS if args.only is None or args.only in m.name)
    if args.list or not chosen:
        for m in MUTATIONS:
            print(f"{m.name}  [{m.file}]")
        raise SystemExit(0 if chosen else "no mutation matches --only")
    rows = check(chosen, args.timeout)
    print()
    print(table(rows))
    raise SystemExit(0 if all(row["result"] == "killed" for row in rows) else 1)


if __name__ == "__main__":
    main()
