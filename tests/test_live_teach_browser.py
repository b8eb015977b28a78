"""Training the robot by voice alone, in a real headless Chromium: ``--learner shaping
--reward none`` on clean images, every feedback spoken into the page's fake microphone and
heard by the real pipeline (Whisper + the sentiment model).

Chromium's fake capture device plays a WAV file (``--use-file-for-fake-audio-capture``) from
its start each time the page opens the microphone, and reads the file anew each time: before
each press the test writes the phrase the step deserves ("Good" when the action balanced the
table, "Bad" otherwise) and holds push-to-talk while it plays. The session is credited by the
start of speech the page records (``recorded_ms_ago``, ``shown_ms_ago``), and the test checks
that the policy learns every state within the feedback budget, and that the page showed each
feedback's measured delay. Seed 6 learns from 28 spoken feedbacks (27 with the scripted
listener of test_live_teacher.py): about 65 s, plus 10 s to load the pipeline, on two busy
cores.

Needs Debian's ``chromium`` and ``chromium-driver`` and the ``selenium`` package (dev extra).
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np
import pytest
from browser_helpers import SELENIUM_MISSING, ServerThread, chromium, missing_browser

# fails instead of skipping where VOICEREWARD_REQUIRE_BROWSER=1 (CI)
if reason := missing_browser():
    pytest.skip(reason, allow_module_level=True)
pytest.importorskip("selenium.webdriver", reason=SELENIUM_MISSING)

from selenium.webdriver.common.action_chains import ActionChains  # noqa: E402
from selenium.webdriver.common.by import By  # noqa: E402
from selenium.webdriver.support.ui import WebDriverWait  # noqa: E402

from voicereward.live.server import create_app  # noqa: E402
from voicereward.live.session import LiveOptions, LiveSession  # noqa: E402
from voicereward.reward.pipeline import VoiceFeedback  # noqa: E402
from voicereward.rl.env import ImageConfig, TableTaskConfig  # noqa: E402
from voicereward.speech.audio import SAMPLE_RATE, save_audio  # noqa: E402
from voicereward.speech.tts import synthesize  # noqa: E402

BUDGET = 150
SESSION = {
    "episodes": 5000,
    "voice_feedbacks": BUDGET,
    "seed": 6,
    "task": TableTaskConfig(
        images=ImageConfig(train_per_class=4, test_per_class=2, nuisance=0.0),
        reward_mode="none",
    ),
}
LEAD_SECONDS = 0.3  # silence before the phrase: the VAD finds where speech starts


def phrase_clips(folder: Path) -> dict[bool, tuple[Path, float]]:
    """The two phrases as WAV files, each with how long to hold the button for it."""
    clips = {}
    for good, text in ((True, "Good"), (False, "Bad")):
        speech = synthesize(text)
        lead = np.zeros(int(LEAD_SECONDS * SAMPLE_RATE), dtype=np.float32)
        tail = np.zeros(int(1.0 * SAMPLE_RATE), dtype=np.float32)
        path = folder / f"{text.lower()}.wav"
        save_audio(path, np.concatenate([lead, speech, tail]))
        clips[good] = (path, LEAD_SECONDS + len(speech) / SAMPLE_RATE + 0.35)
    return clips


def say(fake_microphone: Path, clip: Path) -> None:
    """What the microphone plays when the page opens it next (replaced whole, atomically)."""
    staged = fake_microphone.with_suffix(".next.wav")
    staged.write_bytes(clip.read_bytes())
    os.replace(staged, fake_microphone)


@pytest.fixture(scope="module")
def listener():
    """The real pipeline (Whisper + the embedded sentiment model), loaded once."""
    return VoiceFeedback()


def last_audio(session: LiveSession) -> str | None:
    """The recording of the last utterance heard."""
    return (session.snapshot()["last_feedback"] or {}).get("audio")


def converged(session: LiveSession) -> bool:
    evaluations = session.counters.evaluations
    return bool(evaluations) and evaluations[-1]["converged"]


def test_a_person_trains_the_robot_by_voice_alone_in_chromium(tmp_path, listener):
    session_dir = tmp_path / "session"
    options = LiveOptions(wait_seconds=0, eval_seconds=3600)
    session = LiveSession(str(session_dir), listener, SESSION, options, learner="shaping")
    clips = phrase_clips(tmp_path)
    fake_microphone = tmp_path / "microphone.wav"
    say(fake_microphone, clips[True][0])
    started = time.perf_counter()
    spoken = 0

    with ServerThread(create_app(session)) as server:
        browser = chromium(fake_microphone, tmp_path / "profile")
        try:
            wait = WebDriverWait(browser, 60, poll_frequency=0.05)
            browser.get(server.url)
            talk = browser.find_element(By.ID, "talk")
            while session.counters.feedback_applied < BUDGET and spoken < BUDGET + 20:
                step = wait.until(lambda _: session.snapshot()["waiting"])
                wait.until(
                    lambda b, n=step["step"]: b.find_element(By.ID, "prompt").text.startswith(
                        f"Step {n} "
                    )
                )
                if converged(session):  # graded before the step was shown
                    break
                clip, hold = clips[bool(step["target_reached"])]
                say(fake_microphone, clip)
                before = last_audio(session)
                ActionChains(browser).click_and_hold(talk).pause(hold).release().perform()
                spoken += 1
                # heard: applied (the step moves on) or not understood (it waits, said again)
                wait.until(lambda _, before=before: last_audio(session) != before)
            last = session.snapshot()["last_feedback"]["delay"]
            wait.until(
                lambda b: (
                    (shown := b.find_element(By.ID, "delay").get_attribute("data-seconds"))
                    and abs(float(shown) - last) < 1e-3
                )
            )
            delay_text = browser.find_element(By.ID, "delay").text
        finally:
            browser.quit()

    seconds = time.perf_counter() - started
    accuracy = session.counters.evaluations[-1]["per_state"]
    events = [json.loads(line) for line in (session_dir / "events.jsonl").read_text().splitlines()]
    heard = [e for e in events if e["type"] == "feedback"]
    used = [e for e in heard if e["applied"]]
    delays = [e["delay"] for e in used]
    print(
        f"\n{len(used)} feedbacks applied of {spoken} spoken in {seconds:.0f} s; "
        f"delays {np.percentile(delays, [0, 50, 100]).round(2).tolist()} s; {accuracy}"
    )
    assert converged(session), accuracy
    assert len(used) <= BUDGET
    # every sign the pipeline heard was the one the test meant
    assert all((e["reward"] > 0) == e["target_reached"] for e in used)
    # stamped by the page's recording, the speech starting after the step was shown
    assert all(e["speech_stamp"] == "page" for e in heard)
    assert all(0.0 < d < 2.5 for d in delays), delays
    assert all(e["credit"] and e["credit"][-1]["step"] == e["step"] for e in used)
    assert last == heard[-1]["delay"]
    assert delay_text.startswith("you began to speak"), delay_text
