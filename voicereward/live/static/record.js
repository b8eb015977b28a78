// The recording page: shows the phrase to say, records it with the live page's worklet,
// uploads it as WAV. The server picks the phrase, its label and the file name.
"use strict";

const $ = (id) => document.getElementById(id);

let state = null;      // the last answer of the server (/api/state, or a change)
let recorder = null;   // the recording in progress, see start()
let busy = false;      // an upload or a change is on its way

// a GET without options, a POST with them
async function call(path, options) {
  const response = await fetch(path, options || { cache: "no-store" });
  let data = {};
  try { data = await response.json(); } catch (e) { /* an empty or non-JSON answer */ }
  if (!response.ok) throw new Error(data.error || `${response.status} ${response.statusText}`);
  return data;
}

function showError(message) { $("error").textContent = message || ""; }

function render(s) {
  state = s;
  $("progress").textContent = `${s.recorded} / ${s.total} recorded`;
  const phrase = s.phrase;
  $("phrase").textContent = phrase ? phrase.text
    : "All phrases are recorded. Stop the server (Ctrl+C) and run the eval command it prints.";
  $("meaning").textContent = phrase
    ? (phrase.label > 0 ? "praise (+1): it did well" : "criticism (−1): it did badly") : "";
  $("meaning").className = `meaning ${phrase ? (phrase.label > 0 ? "positive" : "negative") : ""}`;
  $("record").disabled = busy || (!phrase && !recorder);
  $("skip").disabled = busy || !!recorder || !phrase;
  $("undo").disabled = busy || !!recorder || !s.can_undo;
  $("last").textContent = s.last ? `saved ${s.last.path}: “${s.last.text}”` : "";
}

async function change(path, body, headers) {
  busy = true;
  if (state) render(state);
  try {
    render(await call(path, { method: "POST", body, headers }));
    showError("");
    return true;
  } catch (e) {
    showError(e.message);
    return false;
  } finally {
    busy = false;
    if (state) render(state);
  }
}

// -- recording (as the live page does it) -------------------------------------------------

async function start() {
  if (recorder || busy || !state || !state.phrase) return;
  recorder = { phrase: state.phrase.index, chunks: [], ready: null, stopped: false };
  $("record").classList.add("recording");
  $("record").firstChild.textContent = "Stop ";
  showError("");
  render(state);
  const problem = await mic.capture(recorder, state.max_seconds, stop);
  if (problem) { showError(problem); cleanUp(); }
}

function cleanUp() {
  if (!recorder) return;
  mic.close(recorder);
  recorder = null;
  $("record").classList.remove("recording");
  $("record").firstChild.textContent = "Record ";
  if (state) render(state);
}

async function stop() {
  if (!recorder || recorder.stopped) return;
  recorder.stopped = true;
  try { await recorder.ready; } catch (e) { return; }
  if (!recorder) return;
  const { phrase, chunks, rate } = recorder;
  cleanUp();
  const samples = mic.concatenate(chunks);
  if (samples.length < rate * 0.3) { showError("too short: press Record, speak, then Stop"); return; }
  const wav = mic.encodeWav(samples, rate);
  if (await change(`/api/clip?phrase=${phrase}`, wav, { "Content-Type": "audio/wav" })) {
    const playback = $("playback");
    if (playback.src) URL.revokeObjectURL(playback.src);
    playback.src = URL.createObjectURL(wav);
    playback.hidden = false;
  }
}

// -- wiring ---------------------------------------------------------------------------------

function toggle() { if (recorder) stop(); else start(); }

// buttons give up the focus once clicked, so that the space bar always means Record/Stop
$("record").addEventListener("click", (e) => { e.currentTarget.blur(); toggle(); });
document.addEventListener("keydown", (e) => {
  // a focused button (reached with Tab) is pressed by the space bar itself
  if (e.code !== "Space" || e.repeat || e.target.tagName === "BUTTON") return;
  e.preventDefault();
  toggle();
});
$("skip").addEventListener("click", (e) => {
  e.currentTarget.blur();
  if (state && state.phrase) change(`/api/skip?phrase=${state.phrase.index}`);
});
$("undo").addEventListener("click", (e) => { e.currentTarget.blur(); change("/api/undo"); });

call("/api/state").then(render).catch((e) => {
  $("progress").textContent = "server unreachable";
  showError(e.message);
});
