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
  recorder.ready = (async () => {
    const stream = await navigator.mediaDevices.getUserMedia({
      audio: { echoCancellation: false, noiseSuppression: false, autoGainControl: false },
    });
    const context = new AudioContext();
    await context.audioWorklet.addModule("/static/recorder-worklet.js");
    const source = context.createMediaStreamSource(stream);
    const processor = new AudioWorkletNode(context, "recorder");
    const chunks = recorder.chunks;
    processor.port.onmessage = (e) => chunks.push(e.data);
    source.connect(processor);
    processor.connect(context.destination);  // keeps the node pulled; it outputs silence
    Object.assign(recorder, { stream, context, source, processor, rate: context.sampleRate });
    recorder.limit = setTimeout(stop, 1000 * (state.max_seconds - 0.5));
  })();
  try { await recorder.ready; } catch (e) {
    showError(`microphone unavailable: ${e.message}`);
    cleanUp();
  }
}

function cleanUp() {
  if (!recorder) return;
  clearTimeout(recorder.limit);
  if (recorder.processor) { recorder.processor.port.onmessage = null; recorder.processor.disconnect(); }
  if (recorder.source) recorder.source.disconnect();
  if (recorder.stream) recorder.stream.getTracks().forEach((t) => t.stop());
  if (recorder.context) recorder.context.close();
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
  const samples = concatenate(chunks);
  if (samples.length < rate * 0.3) { showError("too short: press Record, speak, then Stop"); return; }
  const wav = encodeWav(samples, rate);
  if (await change(`/api/clip?phrase=${phrase}`, wav, { "Content-Type": "audio/wav" })) {
    const playback = $("playback");
    if (playback.src) URL.revokeObjectURL(playback.src);
    playback.src = URL.createObjectURL(wav);
    playback.hidden = false;
  }
}

function concatenate(chunks) {
  const out = new Float32Array(chunks.reduce((n, c) => n + c.length, 0));
  let offset = 0;
  for (const c of chunks) { out.set(c, offset); offset += c.length; }
  return out;
}

// 16-bit PCM mono WAV at the capture rate (the server resamples to 16 kHz)
function encodeWav(samples, rate) {
  const buffer = new ArrayBuffer(44 + 2 * samples.length);
  const view = new DataView(buffer);
  const text = (offset, s) => { for (let i = 0; i < s.length; i++) view.setUint8(offset + i, s.charCodeAt(i)); };
  text(0, "RIFF"); view.setUint32(4, 36 + 2 * samples.length, true); text(8, "WAVE");
  text(12, "fmt "); view.setUint32(16, 16, true); view.setUint16(20, 1, true); view.setUint16(22, 1, true);
  view.setUint32(24, rate, true); view.setUint32(28, 2 * rate, true); view.setUint16(32, 2, true);
  view.setUint16(34, 16, true); text(36, "data"); view.setUint32(40, 2 * samples.length, true);
  samples.forEach((v, i) => view.setInt16(44 + 2 * i, Math.max(-1, Math.min(1, v)) * 32767, true));
  return new Blob([buffer], { type: "audio/wav" });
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
