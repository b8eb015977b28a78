"""``voicereward record``: the recording page's server stores each posted clip as a 16 kHz
WAV and a manifest row that ``voicereward eval`` reads, resumes, and is guarded as the live
page is (Host, Origin, token off loopback)."""

from __future__ import annotations

import csv

import numpy as np
import pytest
import soundfile as sf
from click.testing import CliRunner
from live_helpers import LOCAL_URL, spoken_wav_bytes, wav_bytes
from starlette.testclient import TestClient

from voicereward.cli.recordings import record_command
from voicereward.errors import UserError
from voicereward.live import recording
from voicereward.live.access import AccessPolicy
from voicereward.live.recording import ClipFolder, Prompt, create_record_app, read_prompts
from voicereward.reward.evaluation import check_audio, read_manifest

PROMPTS = [Prompt("Well done", 1), Prompt("Bad robot", -1), Prompt("Good job", 1)]
PAGE = {"Origin": LOCAL_URL, "Sec-Fetch-Site": "same-origin", "Content-Type": "audio/wav"}
"""The headers the page's fetch sends with a recording."""


def _client(folder, access=None, base_url=LOCAL_URL, **app_options) -> TestClient:
    clips = ClipFolder(folder, PROMPTS, max_seconds=3.0)
    return TestClient(create_record_app(clips, access, **app_options), base_url=base_url)


def _post_clip(client: TestClient, phrase: int, body: bytes, headers=PAGE):
    return client.post(f"/api/clip?phrase={phrase}", content=body, headers=headers)


def _manifest_rows(folder) -> list[dict[str, str]]:
    with open(folder / "manifest.csv", newline="", encoding="utf-8") as handle:
        return list(csv.DictReader(handle))


@pytest.fixture(scope="module")
def well_done() -> bytes:
    """'Well done' spoken by espeak-ng, as the page uploads it: 48 kHz 16-bit mono WAV."""
    return spoken_wav_bytes("Well done", rate=48000)


def test_a_posted_clip_is_saved_as_16_khz_wav_with_a_manifest_row(tmp_path, well_done):
    folder = tmp_path / "me"
    with _client(folder) as client:
        state = client.get("/api/state").json()
        assert state["phrase"] == {"index": 0, "text": "Well done", "label": 1}
        assert (state["recorded"], state["total"], state["can_undo"]) == (0, 3, False)
        answer = _post_clip(client, 0, well_done)
        assert answer.status_code == 200, answer.text
        state = answer.json()
        assert state["recorded"] == 1 and state["phrase"]["index"] == 1 and state["can_undo"]
        assert state["last"] == {"path": "clips/0001.wav", "text": "Well done", "label": "1"}
    info = sf.info(folder / "clips" / "0001.wav")
    assert (info.samplerate, info.channels, info.subtype) == (16000, 1, "PCM_16")
    assert info.duration == pytest.approx(0.6, abs=0.1)
    row = {"path": "clips/0001.wav", "text": "Well done", "label": "1", "voice": "me"}
    assert _manifest_rows(folder) == [row | {"condition": "mic"}]
    clips = read_manifest(folder / "manifest.csv")
    assert [(c.path, c.text, c.label, c.voice, c.condition) for c in clips] == [
        (folder / "clips" / "0001.wav", "Well done", 1, "me", "mic")
    ]
    usable, bad = check_audio(clips)
    assert usable == clips and bad == []


def test_a_rerun_resumes_with_the_phrases_not_recorded_yet(tmp_path, well_done):
    folder = tmp_path / "me"
    with _client(folder) as client:
        assert _post_clip(client, 0, well_done).status_code == 200
    with _client(folder) as client:  # a new server on the same folder
        state = client.get("/api/state").json()
        assert state["recorded"] == 1 and state["phrase"]["text"] == "Bad robot"
        assert not state["can_undo"]  # undo is for this run's clips only
        assert _post_clip(client, 1, spoken_wav_bytes("Bad robot")).status_code == 200
    rows = _manifest_rows(folder)
    assert [(r["path"], r["text"], r["label"]) for r in rows] == [
        ("clips/0001.wav", "Well done", "1"),
        ("clips/0002.wav", "Bad robot", "-1"),
    ]
    assert [c.label for c in read_manifest(folder / "manifest.csv")] == [1, -1]
    # a phrase whose clip was deleted by hand is asked for again
    (folder / "clips" / "0001.wav").unlink()
    with _client(folder) as client:
        state = client.get("/api/state").json()
        assert state["recorded"] == 1 and state["phrase"]["index"] == 0
        assert _post_clip(client, 0, well_done).json()["last"]["path"] == "clips/0003.wav"


def test_the_server_names_the_file_and_label_and_takes_only_the_current_phrase(tmp_path, well_done):
    folder = tmp_path / "me"
    with _client(folder) as client:
        for phrase in (1, 2, 99, -1):
            answer = _post_clip(client, phrase, well_done)
            assert answer.status_code == 409 and "nothing was stored" in answer.json()["error"]
        answer = client.post("/api/clip?phrase=../../x", content=well_done, headers=PAGE)
        assert answer.status_code == 400 and "?phrase=" in answer.json()["error"]
        assert not (folder / "manifest.csv").exists()
        assert list((folder / "clips").iterdir()) == []
        # a later phrase, skipped, comes back once the others are done
        assert client.post("/api/skip?phrase=0", headers=PAGE).json()["phrase"]["index"] == 1
        assert client.post("/api/skip?phrase=0", headers=PAGE).status_code == 409
        assert _post_clip(client, 1, well_done).json()["phrase"]["index"] == 2
        assert _post_clip(client, 2, well_done).json()["phrase"]["index"] == 0
        state = _post_clip(client, 0, well_done).json()
        assert state["phrase"] is None and state["recorded"] == 3
        assert _post_clip(client, 0, well_done).status_code == 409
    # the label is the phrase's, whatever was said
    assert [r["label"] for r in _manifest_rows(folder)] == ["-1", "1", "1"]


def test_undo_drops_the_last_clip_and_asks_for_its_phrase_again(tmp_path, well_done):
    folder = tmp_path / "me"
    with _client(folder) as client:
        assert client.post("/api/undo", headers=PAGE).status_code == 409
        _post_clip(client, 0, well_done)
        _post_clip(client, 1, well_done)
        state = client.post("/api/undo", headers=PAGE).json()
        assert state["recorded"] == 1 and state["phrase"]["index"] == 1
        assert state["last"]["path"] == "clips/0001.wav"
    assert not (folder / "clips" / "0002.wav").exists()
    assert [r["path"] for r in _manifest_rows(folder)] == ["clips/0001.wav"]


def test_uploads_that_are_no_usable_clip_are_refused_unstored(tmp_path):
    folder = tmp_path / "me"
    silent = np.zeros(16000, dtype=np.float32)
    with _client(folder, max_upload_bytes=300_000) as client:
        cases = {
            b"%PDF-1.4 not a recording": (400, "not saved: "),
            wav_bytes(seconds=4.0): (400, "the limit is 3 s"),
            wav_bytes(seconds=0.1): (400, "0.10 s long"),
            spoken_wav_bytes(samples=silent): (400, "the recording is silent"),
            b"\0" * 400_000: (413, "the limit is 300,000"),
        }
        for body, (status, message) in cases.items():
            answer = _post_clip(client, 0, body)
            assert answer.status_code == status and message in answer.json()["error"], message
        answer = _post_clip(client, 0, wav_bytes(), PAGE | {"Content-Type": "text/plain"})
        assert answer.status_code == 415 and "is not audio" in answer.json()["error"]
    assert not (folder / "manifest.csv").exists() and list((folder / "clips").iterdir()) == []


def test_the_page_is_served_locally_and_records_with_the_live_worklet(tmp_path):
    with _client(tmp_path) as client:
        page = client.get("/")
        assert page.status_code == 200 and "/static/record.js" in page.text
        assert "/static/mic.js" in page.text
        assert "http" not in page.text.replace("http-equiv", "")  # nothing from elsewhere
        script = client.get("/static/record.js").text
        assert "mic.capture(" in script and "/api/clip?phrase=" in script
        assert "/static/recorder-worklet.js" in client.get("/static/mic.js").text
        assert client.get("/static/recorder-worklet.js").status_code == 200


def test_foreign_hosts_and_other_sites_are_refused(tmp_path, well_done):
    with _client(tmp_path) as client:
        for path in ("/", "/api/state", "/static/record.js"):
            answer = client.get(path, headers={"Host": "evil.example"})
            assert answer.status_code == 403, path
            assert "is not this server's address" in answer.json()["error"]
        attacks = ({"Host": "evil.example"}, {"Origin": "http://evil.example"})
        for attack in attacks:
            assert _post_clip(client, 0, well_done, PAGE | attack).status_code == 403
            assert client.post("/api/undo", headers=attack).status_code == 403
        cross_site = _post_clip(client, 0, well_done, PAGE | {"Sec-Fetch-Site": "cross-site"})
        assert cross_site.status_code == 403
    assert not (tmp_path / "manifest.csv").exists()


def test_a_server_off_loopback_needs_its_token(tmp_path, well_done):
    access = AccessPolicy.for_host("0.0.0.0")
    own = "http://192.168.1.20:8000"
    with _client(tmp_path, access, base_url=own) as client:
        for path in ("/", "/api/state"):
            answer = client.get(path)
            assert answer.status_code == 403 and "needs its token" in answer.json()["error"]
        page = PAGE | {"Origin": own}
        assert _post_clip(client, 0, well_done, page).status_code == 403
        opened = client.get(f"/?token={access.token}", follow_redirects=False)
        assert opened.status_code == 303 and opened.headers["location"] == "/"
        assert client.get("/").status_code == 200  # the cookie, as a browser sends it
        assert _post_clip(client, 0, well_done, page).status_code == 200
    assert len(_manifest_rows(tmp_path)) == 1


def test_a_phrase_file_is_read_with_its_problems_by_line(tmp_path):
    good = tmp_path / "phrases.csv"
    good.write_text('text,label,note\nNice one,1,x\n"No, not that",-1,\n', encoding="utf-8")
    assert read_prompts(good) == [Prompt("Nice one", 1), Prompt("No, not that", -1)]
    bad = tmp_path / "bad.csv"
    bad.write_text("text,label\nNice one,2\n,1\n", encoding="utf-8")
    with pytest.raises(UserError, match="line 2: label must be 1 or -1.*line 3: empty text"):
        read_prompts(bad)
    (tmp_path / "header.csv").write_text("phrase,sign\nNice,1\n", encoding="utf-8")
    with pytest.raises(UserError, match="lacks the columns text,label"):
        read_prompts(tmp_path / "header.csv")
    assert len(recording.dataset_prompts()) == 100


def test_a_folder_holding_another_csv_as_manifest_is_refused(tmp_path):
    (tmp_path / "manifest.csv").write_text("a,b\n1,2\n", encoding="utf-8")
    with pytest.raises(UserError, match="is not a manifest"):
        ClipFolder(tmp_path, PROMPTS)


def test_the_record_command_serves_the_folder_and_names_the_eval_command(
    tmp_path, monkeypatch, well_done
):
    served = []

    def serve(clips, host, port, access):  # records one clip instead of serving
        served.append((host, port, access.token))
        clips.add(clips.state()["phrase"]["index"], well_done)

    monkeypatch.setattr("voicereward.live.recording.serve", serve)
    phrases = tmp_path / "phrases.csv"
    phrases.write_text("text,label\nWell done,1\nBad robot,-1\n", encoding="utf-8")
    out = tmp_path / "me"
    result = CliRunner().invoke(record_command, ["--out", str(out), "--phrases", str(phrases)])
    assert result.exit_code == 0, result.output
    assert "0 of 2 phrases recorded" in result.output
    assert "open http://127.0.0.1:8000/ in a browser" in result.output
    assert "1 of 2 phrases recorded" in result.output
    assert f"voicereward eval --manifest {out / 'manifest.csv'}" in result.output
    assert served == [("127.0.0.1", 8000, None)]
    missing = tmp_path / "missing.csv"
    bad = CliRunner().invoke(record_command, ["--out", str(out), "--phrases", str(missing)])
    assert bad.exit_code == 2 and "error: phrase file" in bad.output and not served[1:]
