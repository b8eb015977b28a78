"""``voicereward live``: train the table-balancing DQN by talking to it in a local web page
(voicereward.live). The server and session are imported when the command runs, so that a test
can replace ``voicereward.live.server.serve``."""

from __future__ import annotations

from pathlib import Path

import click

from voicereward.cli import options as opt
from voicereward.cli import quiet


@click.command("live")
@opt.server_options
@opt.folder_option(
    "--session",
    "session_dir",
    output=True,
    default="live-session",
    help="Session folder: every feedback and the training state are saved here; an "
    "existing session folder is resumed.",
)
@click.option(
    "--feedback-budget",
    type=click.IntRange(0, opt.MAX_EPISODES),
    default=None,
    help="Feedbacks the session asks for, one per episode from the start (Consec-VF) "
    "[new session: 100].",
)
@opt.optimizer_option(None, "Optimizer of the Q-network [new session: adam].")
@opt.seed_option("Seed of network, env and exploration [0].", default=None)
@click.option(
    "--episodes",
    type=click.IntRange(1, opt.MAX_EPISODES),
    default=None,
    help="Training episodes [20000].",
)
@opt.image_folder_option(
    "Real table images, one sub-folder per state, instead of rendered ones (new session)."
)
@click.option(
    "--learner",
    type=click.Choice(["dqn", "tamer", "shaping"]),
    default=None,
    help="What learns from the feedback: dqn (the paper's, feedback added to the reward), "
    "tamer or shaping (feedback learners: every step waits for feedback, credited by the "
    "start of speech) [new session: dqn].",
)
@click.option(
    "--reward",
    type=click.Choice(["table1", "none", "sparse"]),
    default=None,
    help="The environment's reward: table1 (the paper's), none (the voice is the only "
    "teacher) or sparse (only on balance) [new session: table1].",
)
@click.option(
    "--wait-seconds",
    type=opt.finite_float(0.0, opt.MAX_WAIT_SECONDS),
    default=30.0,
    show_default=True,
    help="How long a step waits for feedback before going on without it (0: until "
    "feedback or skip).",
)
@opt.asr_option
@opt.snap_option
@opt.sentiment_option
@opt.friendly_errors
def live_command(
    host: str,
    port: int,
    session_dir: str,
    feedback_budget: int | None,
    optimizer: str | None,
    seed: int | None,
    episodes: int | None,
    image_folder: str | None,
    learner: str | None,
    reward: str | None,
    wait_seconds: float,
    asr_engine: str,
    snap_vocabulary: float | None,
    sentiment_model: str | None,
) -> None:
    """Train the table-balancing DQN by talking to it, in a local web page.

    Open the printed address, watch the robot's action, hold the button (or the space bar)
    and say how it did. Ctrl+C stops and saves; run again with the same --session to resume.
    With --learner shaping --reward none the robot learns from your voice alone.
    """
    # a port that cannot be served fails before the models load or the session folder exists
    opt.check_port(host, port)
    from voicereward.live.access import AccessPolicy
    from voicereward.live.record import SessionRecord
    from voicereward.live.server import serve
    from voicereward.live.session import LiveOptions, LiveSession, resolve_config
    from voicereward.live.teacher import listener_gate, resolve_learner
    from voicereward.reward.pipeline import VoiceFeedback
    from voicereward.rl.env import ImageConfig, TableTaskConfig

    overrides = {
        name: value
        for name, value in {
            "voice_feedbacks": feedback_budget,
            "optimizer": optimizer,
            "seed": seed,
            "episodes": episodes,
        }.items()
        if value is not None
    }
    if image_folder is not None or reward is not None:
        images = ImageConfig() if image_folder is None else ImageConfig(folder=image_folder)
        overrides["task"] = TableTaskConfig(images=images, reward_mode=reward or "table1")
    # refuse contradicting settings before the models take seconds to load (a new session's
    # folder is made once they have)
    stored = SessionRecord(session_dir).load_config() if Path(session_dir).is_dir() else None
    resolve_config(stored, overrides)
    gate = listener_gate(resolve_learner(stored, learner))
    quiet.note("loading the speech and sentiment models...")
    listener = VoiceFeedback(
        asr_engine,
        sentiment_model,
        min_confidence=gate,
        asr_options=opt.engine_options(asr_engine, snap_vocabulary),
    )
    options = LiveOptions(wait_seconds=wait_seconds)
    session = LiveSession(session_dir, listener, overrides, options, learner)
    counters = session.counters
    if session.resumed:
        click.echo(
            f"resuming {session_dir}: episode {counters.episode}, "
            f"{counters.feedback_applied} of {session.budget} feedbacks given"
        )
    else:
        taught = ""
        if session.learner != "dqn" or session.config.task.reward_mode != "table1":
            taught = f", learner {session.learner}, reward {session.config.task.reward_mode}"
        click.echo(
            f"new session in {session_dir} ({session.config.optimizer}, seed "
            f"{session.config.seed}, {session.budget} feedbacks{taught})"
        )
    access = AccessPolicy.for_host(host)
    if access.token is not None:
        click.echo(f"serving on {host}: the page and API need the token in this address")
    click.echo(f"open {access.url(host, port)} in a browser; Ctrl+C stops and saves")
    serve(session, host, port, access)
