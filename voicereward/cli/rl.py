"""The table task's commands: ``images`` renders its images (voicereward.rl.images), ``train``
trains and evaluates one interactive DQN on it (voicereward.rl.dqn)."""

from __future__ import annotations

import click

from voicereward.cli import options as opt
from voicereward.cli import quiet


@click.command("images")
@opt.folder_option(
    "--out",
    required=True,
    output=True,
    help="Folder to write <state>/<state>_NNNN.png and contact_sheet.png into.",
)
@click.option(
    "--per-class",
    type=opt.count(1, opt.MAX_IMAGES),
    default=20,
    show_default=True,
    help="Images to render per state.",
)
@opt.seed_option("Seed that fixes the rendered images.")
@click.option(
    "--split",
    type=click.Choice(["train", "test"]),
    default="train",
    show_default=True,
    help="Which split of the seed to render (the two never share an image).",
)
@opt.nuisance_option("Nuisance variation, 0 (clean) to 1 (heavy); default: the environment's.")
@click.option(
    "--sheet-columns",
    type=opt.count(1, 1000),
    default=8,
    show_default=True,
    help="Images per state on the contact sheet.",
)
@opt.friendly_errors
def images_command(
    out: str, per_class: int, seed: int, split: str, nuisance: float | None, sheet_columns: int
) -> None:
    """Render a sample set of table images, one sub-folder per human state."""
    from pathlib import Path

    from voicereward.rl.env import ImageConfig
    from voicereward.rl.images import contact_sheet, render_bank, write_image_folder

    level = ImageConfig().nuisance if nuisance is None else nuisance
    bank = render_bank(per_class, seed, split, level)
    written = write_image_folder(bank, out)
    sheet_path = Path(out) / "contact_sheet.png"
    contact_sheet(bank, sheet_columns).save(sheet_path)
    click.echo(f"wrote {len(written)} images to {out}/<state>/ and {sheet_path}")


@click.command("train")
@click.option(
    "--feedback",
    type=click.Choice(list(opt.FEEDBACK_SCHEDULES)),
    default="none",
    show_default=True,
    help="Feedback schedule: none (baseline DQN), consec (Consec-VF), prdc (Prdc-VF).",
)
@opt.optimizer_option(
    "adam", "Optimizer of the Q-network (learning rate 0.001 for all, as in Table 3)."
)
@click.option(
    "--episodes",
    type=opt.count(1, opt.MAX_EPISODES),
    default=20_000,
    show_default=True,
    help="Training episodes.",
)
@opt.seed_option("Seed of network, env and trainer.")
@opt.trainer_option(
    "Who gives the feedback: voice (speech -> ASR -> sentiment), text (sentiment of the phrase "
    "text), oracle (exact +/-1)."
)
@opt.image_folder_option(
    "Train on real images from this folder (one sub-folder per state) instead of rendered ones."
)
@opt.nuisance_option("Nuisance variation of rendered images, 0 (clean) to 1 (heavy).")
@opt.image_count_options
@click.option(
    "--eval-every",
    type=opt.count(0, opt.MAX_EPISODES),
    default=0,
    show_default=True,
    help="Also evaluate the greedy policy every N episodes (0: only at the end).",
)
@opt.folder_option(
    "--out", output=True, help="Output folder [default: runs/<feedback>-<optimizer>-seed<seed>]."
)
@opt.json_option("Print the JSON summary; no progress bar.")
@opt.friendly_errors
def train_command(
    feedback: str,
    optimizer: str,
    episodes: int,
    seed: int,
    trainer: str,
    image_folder: str | None,
    nuisance: float | None,
    train_images: int,
    test_images: int,
    eval_every: int,
    out: str | None,
    as_json: bool,
) -> None:
    """Train the paper's interactive DQN on the table-balancing task and evaluate it."""
    out_dir = out or f"runs/{feedback}-{optimizer}-seed{seed}"
    opt.check_output_folder(out_dir)  # the default too, before training, not after
    import dataclasses
    import json

    from tqdm import tqdm

    from voicereward.rl.dqn import DQNConfig, save_run, train
    from voicereward.rl.env import ImageConfig, TableTaskConfig
    from voicereward.rl.feedback import make_trainer

    image_config = ImageConfig(
        folder=image_folder, train_per_class=train_images, test_per_class=test_images, seed=seed
    )
    if nuisance is not None:
        image_config = dataclasses.replace(image_config, nuisance=nuisance)
    config = DQNConfig(
        optimizer=optimizer,
        feedback=feedback,
        episodes=episodes,
        seed=seed,
        eval_every=eval_every,
        task=TableTaskConfig(images=image_config),
    )
    feedback_trainer = None if feedback == "none" else make_trainer(trainer, seed)
    bar_off = as_json or not quiet.progress()
    with tqdm(total=episodes, unit="ep", disable=bar_off, mininterval=0.5) as bar:
        result = train(config, feedback_trainer, on_episode=lambda _: bar.update(1))
    paths = save_run(result, out_dir)
    summary = json.loads(paths["summary"].read_text())
    if as_json:
        opt.echo_json(summary)
        return
    verdict = "converged" if result.converged else "not converged"
    click.echo(
        f"{verdict} (every state >= {config.convergence_threshold:.0%} optimal on held-out "
        f"images) after {episodes} episodes, {result.steps} steps, {result.seconds:.1f} s"
    )
    for state, accuracy in result.per_state_accuracy.items():
        click.echo(f"  {state:>8}: {accuracy:.1%}")
    if feedback != "none":
        click.echo(
            f"feedback: {result.feedback_given} of {result.feedback_episodes} understood "
            f"({result.trainer_label})"
        )
    click.echo(f"wrote {', '.join(str(p) for p in paths.values())}")
