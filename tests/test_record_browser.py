"""``voicereward record``'s page in a real headless Chromium whose microphone "hears" a
synthesized phrase.

Chromium's fake capture device plays a WAV file (``--use-file-for-fake-audio-capture``),
from its start each time the page opens the microphone. The test presses Record, waits while
the phrase plays, presses Stop, and checks that the server stored the clip (a 16 kHz WAV
holding the phrase, a manifest row that ``voicereward eval`` reads) and that the page moved
on to the next phrase; the second phrase is recorded with the space bar, after which the
page says that every phrase is recorded. Needs Debian's ``chromium`` and
``chromium-driver`` (``.ci/run`` installs them) and the ``selenium`` package (dev extra).
"""

from __future__ import annotations

import csv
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
from selenium.webdriver.common.keys import Keys  # noqa: E402
from selenium.webdriver.support.ui import WebDriverWait  # noqa: E402

from voicereward.live.recording import (  # noqa: E402
    MANIFEST_FILE,
    ClipFolder,
    create_record_app,
    read_prompts,
)
from voicereward.reward.evaluation import read_manifest  # noqa: E402
from voicereward.speech.audio import SAMPLE_RATE, load_audio, save_audio  # noqa: E402
from voicereward.speech.tts import synthesize  # noqa: E402

PHRASES = [("Well done", 1), ("Bad robot", -1)]
SPOKEN = "Well done"
"""What the fake microphone says, for both phrases (the label is the server's, not heard)."""
LEAD_SECONDS = 0.5
RECORD_SECONDS = 2.5
"""How long Record is on: the lead silence, the phrase (about a second) and some silence."""


def speech_wav(path: Path) -> tuple[Path, np.ndarray]:
    """The spoken phrase with silence before it and enough after to outlast the recording;
    returns the file and the phrase's own samples."""
    speech = synthesize(SPOKEN)
    lead = np.zeros(int(LEAD_SECONDS * SAMPLE_RATE), dtype=np.float32)
    tail = np.zeros(int((RECORD_SECONDS + 2.0) * SAMPLE_RATE), dtype=np.float32)
    save_audio(path, np.concatenate([lead, speech, tail]))
    return path, speech


def phrase_file(path: Path) -> Path:
    with path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(["text", "label"])
        writer.writerows(PHRASES)
    return path


def text_of(browser, element_id: str) -> str:
    return browser.find_element(By.ID, element_id).text


def manifest_rows(folder: Path) -> list[dict[str, str]]:
    """The manifest's rows whose audio file exists (none while there is no manifest)."""
    manifest = folder / MANIFEST_FILE
    if not manifest.is_file():
        return []
    with manifest.open(newline="", encoding="utf-8") as handle:
        return [row for row in csv.DictReader(handle) if (folder / row["path"]).is_file()]


def recording_button_says(browser, word: str) -> bool:
    return text_of(browser, "record").startswith(word)


def check_clip(path: Path, speech: np.ndarray) -> float:
    """The clip decodes, lasts about as long as Record was on, and holds the whole phrase
    (some stretch of it matches the synthesized samples); returns its length in seconds."""
    clip = load_audio(path)
    seconds = clip.size / SAMPLE_RATE
    assert RECORD_SECONDS - 0.8 < seconds < RECORD_SECONDS + 1.5, seconds
    # normalised cross-correlation of the phrase with each stretch of the clip as long
    energy = np.concatenate([[0.0], np.cumsum(clip.astype(np.float64) ** 2)])
    window = energy[speech.size :] - energy[: -speech.size]
    dots = np.correlate(clip, speech, mode="valid")
    match = dots / np.sqrt(np.maximum(window, 1e-12) * float(np.dot(speech, speech)))
    assert float(match.max()) > 0.95, float(match.max())
    return seconds


def test_recording_a_phrase_in_chromium_stores_it_and_shows_the_next(tmp_path):
    folder = tmp_path / "me"
    clips = ClipFolder(folder, read_prompts(phrase_file(tmp_path / "phrases.csv")))
    fake_audio, speech = speech_wav(tmp_path / "well_done.wav")

    with ServerThread(create_record_app(clips)) as server:
        browser = chromium(fake_audio, tmp_path / "profile", window="1040,900")
        try:
            wait = WebDriverWait(browser, 20)
            browser.get(server.url)
            wait.until(lambda b: text_of(b, "progress") == "0 / 2 recorded")
            assert text_of(browser, "phrase") == "Well done"
            assert "praise" in text_of(browser, "meaning")
            record = browser.find_element(By.ID, "record")
            wait.until(lambda _: record.is_enabled())

            # the Record button: press, let the phrase play, press again (it now says Stop)
            record.click()
            wait.until(lambda b: recording_button_says(b, "Stop"))
            time.sleep(RECORD_SECONDS)
            record.click()
            stopped = time.perf_counter()
            rows = WebDriverWait(browser, 20, poll_frequency=0.05).until(
                lambda _: manifest_rows(folder)
            )
            stored_after = time.perf_counter() - stopped
            assert [(r["text"], r["label"]) for r in rows] == [("Well done", "1")]
            assert rows[0]["path"] == "clips/0001.wav"
            first = check_clip(folder / rows[0]["path"], speech)

            # the page goes on with the second phrase, and offers the clip to play back
            wait.until(lambda b: text_of(b, "progress") == "1 / 2 recorded")
            assert text_of(browser, "phrase") == "Bad robot"
            assert "criticism" in text_of(browser, "meaning")
            assert text_of(browser, "last") == "saved clips/0001.wav: “Well done”"
            assert recording_button_says(browser, "Record")
            assert browser.find_element(By.ID, "playback").is_displayed()
            assert text_of(browser, "error") == ""

            # the space bar is Record/Stop too (the fake microphone starts its file again)
            ActionChains(browser).send_keys(Keys.SPACE).perform()
            wait.until(lambda b: recording_button_says(b, "Stop"))
            time.sleep(RECORD_SECONDS)
            ActionChains(browser).send_keys(Keys.SPACE).perform()
            wait.until(lambda b: text_of(b, "progress") == "2 / 2 recorded")
            assert text_of(browser, "phrase").startswith("All phrases are recorded")
            assert text_of(browser, "error") == ""
            assert not record.is_enabled()
            assert not browser.find_element(By.ID, "skip").is_enabled()
        finally:
            browser.quit()

    rows = manifest_rows(folder)
    assert [(r["path"], r["text"], r["label"]) for r in rows] == [
        ("clips/0001.wav", "Well done", "1"),
        ("clips/0002.wav", "Bad robot", "-1"),
    ]
    second = check_clip(folder / rows[1]["path"], speech)
    manifest = read_manifest(folder / MANIFEST_FILE)
    assert [(c.path.name, c.text, c.label, c.voice, c.condition) for c in manifest] == [
        ("0001.wav", "Well done", 1, "me", "mic"),
        ("0002.wav", "Bad robot", -1, "me", "mic"),
    ]
    assert all(c.path.is_file() for c in manifest)
    print(
        f"\nclips of {first:.2f} s and {second:.2f} s (Record on {RECORD_SECONDS} s); "
        f"stop -> manifest row: {1000 * stored_after:.0f} ms"
    )
