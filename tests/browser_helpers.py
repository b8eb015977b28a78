"""Shared pieces of the real-browser tests: the Chromium check, a uvicorn server on a free
loopback port in a background thread, and a headless Chromium whose fake microphone plays a
WAV file. Needs Debian's ``chromium`` and ``chromium-driver`` and the ``selenium`` package
(dev extra); selenium is imported only when a browser is launched."""

from __future__ import annotations

import os
import socket
import threading
import time
from pathlib import Path

CHROMIUM = Path("/usr/bin/chromium")
CHROMEDRIVER = Path("/usr/bin/chromedriver")

MISSING = "needs Debian's chromium and chromium-driver (apt-get install chromium chromium-driver)"
SELENIUM_MISSING = "needs selenium (the dev extra)"


def missing_browser() -> str | None:
    """Why the browser tests cannot run here (None when they can): the test module skips
    with it. CI sets VOICEREWARD_REQUIRE_BROWSER=1 after installing the browser: there a skip
    would hide a broken install, so this raises instead."""
    if CHROMIUM.is_file() and CHROMEDRIVER.is_file():
        return None
    if os.environ.get("VOICEREWARD_REQUIRE_BROWSER") == "1":
        raise RuntimeError(MISSING)
    return MISSING


class ServerThread:
    """uvicorn serving an app on a free loopback port, in a background thread."""

    def __init__(self, app) -> None:
        import uvicorn

        self.socket = socket.socket()
        self.socket.bind(("127.0.0.1", 0))
        self.url = f"http://127.0.0.1:{self.socket.getsockname()[1]}/"
        self.server = uvicorn.Server(uvicorn.Config(app, log_level="warning"))
        self.thread = threading.Thread(target=self.server.run, args=([self.socket],))

    def __enter__(self) -> ServerThread:
        self.thread.start()
        deadline = time.monotonic() + 30
        while not self.server.started:
            if time.monotonic() > deadline or not self.thread.is_alive():
                raise RuntimeError("the server did not start")
            time.sleep(0.05)
        return self

    def __exit__(self, *exc) -> None:
        self.server.should_exit = True
        self.thread.join(30)


def chromium(fake_audio: Path, profile: Path, window: str = "1040,1000"):
    """Headless Chromium whose microphone plays ``fake_audio`` (once, from its start each
    time the page opens the microphone), granting media access without asking."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = str(CHROMIUM)
    for flag in (
        "--headless=new",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-dev-shm-usage",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--disable-quic",
        "--no-first-run",
        f"--window-size={window}",
        "--autoplay-policy=no-user-gesture-required",
        "--use-fake-ui-for-media-stream",
        "--use-fake-device-for-media-stream",
        f"--use-file-for-fake-audio-capture={fake_audio}%noloop",
        f"--user-data-dir={profile}",
    ):
        options.add_argument(flag)
    return webdriver.Chrome(options=options, service=Service(str(CHROMEDRIVER)))
