"""The live page in a real headless Chromium whose microphone "hears" a synthesized phrase.

Chromium's fake capture device plays a WAV file (``--use-file-for-fake-audio-capture``); the
test holds push-to-talk while it plays, and checks that the page shows the transcript and a
positive feedback value, and that the agent took the update. Needs Debian's ``chromium`` and
``chromium-driver`` (``.ci/run`` installs them) and the ``selenium`` package (dev extra).

Set ``VOICEREWARD_SCREENSHOT=docs/live.png`` to also copy the page's screenshot there.
"""

from __future__ import annotations

import json
import os
import shutil
import time
from pathlib import Path

import numpy as np
import pytest
from browser_helpers import SELENIUM_MISSING, ServerThread, chromium, missing_browser
from live_helpers import SMALL

# fails instead of skipping where VOICEREWARD_REQUIRE_BROWSER=1 (CI)
if reason := missing_browser():
    pytest.skip(reason, allow_module_level=True)
pytest.importorskip("selenium.webdriver", reason=SELENIUM_MISSING)

from selenium.webdriver.common.action_chains import ActionChains  # noqa: E402
from selenium.webdriver.common.by import By  # noqa: E402
from selenium.webdriver.common.keys import Keys  # noqa: E402
from selenium.webdriver.support.ui import WebDriverWait  # noqa: E402

from voicereward.live.server import create_app  # noqa: E402
from voicereward.live.session import LiveOptions, LiveSession  # noqa: E402
from voicereward.reward.pipeline import VoiceFeedback  # noqa: E402
from voicereward.rl.env import ImageConfig, TableTaskConfig  # noqa: E402
from voicereward.speech.audio import SAMPLE_RATE, save_audio  # noqa: E402
from voicereward.speech.tts import synthesize  # noqa: E402

PHRASE = "Well done"
HOLD_SECONDS = 2.0
BROWSER_SESSION = SMALL | {
    "voice_feedbacks": 5,
    # the environment's default nuisance, so the screenshot shows realistic images
    "task": TableTaskConfig(images=ImageConfig(train_per_class=4, test_per_class=2)),
}


def spoken_phrase_wav(path: Path) -> Path:
    """The phrase, with a little silence before and enough after to outlast the hold."""
    speech = synthesize(PHRASE)
    silence = np.zeros(int(0.3 * SAMPLE_RATE), dtype=np.float32)
    tail = np.zeros(int(HOLD_SECONDS * SAMPLE_RATE), dtype=np.float32)
    save_audio(path, np.concatenate([silence, speech, tail]))
    return path


def message_of(browser) -> str:
    return browser.find_element(By.ID, "feedback-message").text


def page_shows_waiting(browser, session: LiveSession) -> int:
    """Wait until the page shows the step the session waits on; returns that step."""
    step = WebDriverWait(browser, 30).until(lambda _: session.snapshot()["waiting"])["step"]
    WebDriverWait(browser, 30).until(
        lambda b: b.find_element(By.ID, "prompt").text.startswith(f"Step {step} ")
    )
    return step


@pytest.fixture(scope="module")
def listener():
    """The real pipeline (Whisper + the embedded sentiment model), loaded once."""
    return VoiceFeedback()


def test_push_to_talk_in_chromium_gives_the_waiting_step_a_positive_feedback(tmp_path, listener):
    session_dir = tmp_path / "session"
    options = LiveOptions(wait_seconds=0, eval_seconds=60)
    session = LiveSession(str(session_dir), listener, BROWSER_SESSION, options)
    fake_audio = spoken_phrase_wav(tmp_path / "well_done.wav")
    not_audio = tmp_path / "notes.txt"
    not_audio.write_text("this is not a recording")

    with ServerThread(create_app(session)) as server:
        browser = chromium(fake_audio, tmp_path / "profile")
        try:
            wait = WebDriverWait(browser, 30)
            browser.get(server.url)
            talk = browser.find_element(By.ID, "talk")
            waiting_step = page_shows_waiting(browser, session)

            ActionChains(browser).click_and_hold(talk).pause(HOLD_SECONDS).release().perform()
            released = time.perf_counter()
            latency = wait.until(
                lambda b: b.find_element(By.ID, "latency").get_attribute("data-milliseconds")
            )
            seen_after = time.perf_counter() - released
            transcript = browser.find_element(By.ID, "transcript").text
            value = browser.find_element(By.ID, "feedback-value").text
            message = message_of(browser)
            print(
                f"\nrelease -> feedback shown: {latency} ms (page clock), "
                f"{1000 * seen_after:.0f} ms (test clock); heard {transcript!r} -> {value}"
            )
            assert "well done" in transcript.lower()
            assert float(value) > 0
            assert message == f"applied to step {waiting_step}"
            wait.until(lambda b: b.find_element(By.ID, "remaining").text == "4 / 5")
            wait.until(lambda b: int(b.find_element(By.ID, "steps").text) > waiting_step)
            second_step = page_shows_waiting(browser, session)
            screenshot = tmp_path / "live.png"
            browser.save_screenshot(str(screenshot))
            if target := os.environ.get("VOICEREWARD_SCREENSHOT"):
                shutil.copyfile(screenshot, target)

            # the space bar is push-to-talk too (the fake microphone starts its file again)
            browser.execute_script("document.activeElement.blur()")  # keys go to the page
            ActionChains(browser).key_down(Keys.SPACE).pause(HOLD_SECONDS).key_up(
                Keys.SPACE
            ).perform()
            wait.until(lambda b: b.find_element(By.ID, "remaining").text == "3 / 5")
            assert f"applied to step {second_step}" in message_of(browser)

            # a file that is not audio: refused, and the page says why
            third_step = page_shows_waiting(browser, session)
            browser.find_element(By.ID, "file-input").send_keys(str(not_audio))
            error = wait.until(lambda b: b.find_element(By.ID, "error").text)
            assert "the upload is not audio" in error
            assert session.snapshot()["waiting"]["step"] == third_step
        finally:
            browser.quit()

    events = [json.loads(line) for line in (session_dir / "events.jsonl").read_text().splitlines()]
    applied = [e for e in events if e["applied"]]
    assert [e["step"] for e in applied] == [waiting_step, second_step]
    for event in applied:
        assert "well done" in event["transcript"].lower() and event["reward"] > 0
        assert (session_dir / event["audio"]).is_file()
    assert session.counters.feedback_applied == 2
