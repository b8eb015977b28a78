"""The examples under examples/ run end to end (a few steps each) and report feedback."""

import runpy
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def run_example(name: str, argv: list[str]) -> None:
    runpy.run_path(str(EXAMPLES / f"{name}.py"), run_name=name)["main"](argv)


@pytest.mark.parametrize(
    "name, argv, expected",
    [
        # 40 steps: 10 fed back (the first burst of 10), learning from step 20
        ("cartpole_text_feedback", ["--steps", "40", "--eval-episodes", "1"], "of 10 asked"),
        # 2 feedback episodes, each one voice clip through TTS, Whisper and MiniLM
        ("sb3_dqn_voice", ["--steps", "24", "--feedbacks", "2", "--voices", "en-us"], "of 2 asked"),
        (
            "cleanrl_style_loop",
            ["--steps", "24", "--feedbacks", "2", "--learning-starts", "8"],
            "of 2 spoken",
        ),
    ],
)
def test_example_runs_with_a_few_steps(name, argv, expected, capsys):
    run_example(name, argv)
    out = capsys.readouterr().out
    assert expected in out and "greedy" in out, out
