// The live trainer page: polls /api/state, records push-to-talk speech, uploads it as WAV.
// Plain JS, no libraries: everything the page needs comes from this server.
"use strict";

const $ = (id) => document.getElementById(id);
const POLL_MS = 250;

let state = null;          // the last /api/state answer
let recorder = null;       // the recording in progress, see startRecording()
let shownImages = {};      // img element id -> image index shown
let shown = { step: null, at: 0 };  // the waiting step on screen, since performance.now() `at`

// -- server calls -------------------------------------------------------------------------

async function post(path, body, headers) {
  const response = await fetch(path, { method: "POST", body, headers });
  let data = {};
  try { data = await response.json(); } catch (e) { /* an empty or non-JSON answer */ }
  if (!response.ok) throw new Error(data.error || `${response.status} ${response.statusText}`);
  return data;
}

function showError(message) { $("error").textContent = message || ""; }

// -- the state display ----------------------------------------------------------------------

function setImage(id, index) {
  if (index === undefined || index === null || shownImages[id] === index) return;
  $(id).src = `/api/image/${index}.png`;
  shownImages[id] = index;
}

function formatSigned(value, digits = 2) {
  return value === null || value === undefined ? "none" : (value >= 0 ? "+" : "") + value.toFixed(digits);
}

function render(s) {
  const status = $("status");
  status.textContent = s.status === "waiting" && s.wait_left !== null
    ? `waiting for feedback (${Math.ceil(s.wait_left)} s)` : s.status;
  status.className = `status ${s.status}`;
  $("run-info").textContent = `${s.optimizer}, seed ${s.seed}, ${s.episodes} episodes` +
    (s.learner && s.learner !== "dqn" ? `, learner ${s.learner}` : "") +
    (s.reward_mode && s.reward_mode !== "table1" ? `, reward ${s.reward_mode}` : "") +
    (s.resumed ? ", resumed" : "");
  if (s.waiting && s.waiting.step !== shown.step) shown = { step: s.waiting.step, at: performance.now() };
  const step = s.waiting || s.last_step;
  if (step) {
    setImage("image-before", step.obs);
    setImage("image-after", step.next_obs);
    $("state-before").textContent = step.state;
    $("state-after").textContent = step.next_state + (step.target_reached ? " (balanced)" : "");
    $("action").textContent = step.action_name;
    $("env-reward").textContent = formatSigned(step.env_reward, 1);
  }
  $("prompt").textContent = s.waiting
    ? `Step ${s.waiting.step} (episode ${s.waiting.episode + 1}): was that right? Hold the button and tell the robot.`
    : { finished: "Training finished.", paused: "Paused.", stopped: "Stopped.",
        error: `Training stopped on an error: ${s.error}`,
        stalled: `Training waits: ${s.error}` }[s.status] ||
      (s.feedback_remaining > 0 ? "The robot is moving…" : "No feedback left: training on its own.");
  $("talk").disabled = !s.waiting && !recorder;
  $("skip").disabled = !s.waiting;
  $("pause").textContent = s.paused ? "Resume" : "Pause";
  $("remaining").textContent = `${s.feedback_remaining} / ${s.feedback_budget}`;
  $("episode").textContent = `${s.episode} / ${s.episodes}`;
  $("steps").textContent = s.steps;
  $("total-reward").textContent = formatSigned(s.total_reward, 1);
  $("accuracy").textContent = s.accuracy ? `${(100 * s.accuracy.mean).toFixed(0)}%` : "–";
  drawChart($("loss-chart"), s.loss, { log: true, color: "#2255aa" });
  drawChart($("accuracy-chart"), s.accuracy_history,
    { min: 0, max: 1, color: "#1b7a2f", threshold: s.threshold, percent: true });
}

async function poll() {
  try {
    const response = await fetch("/api/state", { cache: "no-store" });
    state = await response.json();
    render(state);
  } catch (e) {
    $("status").textContent = "server unreachable";
    $("status").className = "status error";
  }
  setTimeout(poll, POLL_MS);
}

// -- charts (canvas, no library) ----------------------------------------------------------

function drawChart(canvas, points, options) {
  const ctx = canvas.getContext("2d");
  const w = canvas.width, h = canvas.height, left = 44, bottom = 18, top = 8, right = 8;
  ctx.clearRect(0, 0, w, h);
  ctx.font = "11px system-ui";
  ctx.fillStyle = "#667";
  const usable = (points || []).filter((p) => Number.isFinite(p[1]) && (!options.log || p[1] > 0));
  if (usable.length === 0) { ctx.fillText("no data yet", w / 2 - 30, h / 2); return; }
  const f = options.log ? Math.log10 : (v) => v;
  const ys = usable.map((p) => f(p[1]));
  let lo = options.min !== undefined ? options.min : Math.min(...ys);
  let hi = options.max !== undefined ? options.max : Math.max(...ys);
  if (hi - lo < 1e-9) { lo -= 0.5; hi += 0.5; }
  const x0 = usable[0][0], x1 = Math.max(usable[usable.length - 1][0], x0 + 1);
  const px = (x) => left + (w - left - right) * (x - x0) / (x1 - x0);
  const py = (y) => top + (h - top - bottom) * (1 - (y - lo) / (hi - lo));
  ctx.strokeStyle = "#ccd";
  ctx.strokeRect(left, top, w - left - right, h - top - bottom);
  const label = (v) => options.log ? Math.pow(10, v).toPrecision(2)
    : options.percent ? `${Math.round(100 * v)}%` : v.toFixed(2);
  ctx.fillText(label(hi), 2, top + 8);
  ctx.fillText(label(lo), 2, h - bottom);
  ctx.fillText(`episode ${x0}`, left, h - 4);
  ctx.fillText(`${x1}`, w - right - 30, h - 4);
  if (options.threshold !== undefined) {
    ctx.setLineDash([4, 3]);
    ctx.strokeStyle = "#999";
    ctx.beginPath();
    ctx.moveTo(left, py(options.threshold));
    ctx.lineTo(w - right, py(options.threshold));
    ctx.stroke();
    ctx.setLineDash([]);
  }
  ctx.strokeStyle = options.color;
  ctx.lineWidth = 1.5;
  ctx.beginPath();
  usable.forEach((p, i) => {
    const x = px(p[0]), y = py(f(p[1]));
    if (i === 0) ctx.moveTo(x, y); else ctx.lineTo(x, y);
  });
  ctx.stroke();
  if (usable.length === 1) ctx.fillRect(px(usable[0][0]) - 2, py(ys[0]) - 2, 4, 4);
}

// -- push-to-talk ---------------------------------------------------------------------------

async function startRecording() {
  if (recorder || !state || !state.waiting) return;
  const step = state.waiting.step;
  recorder = { step, chunks: [], ready: null, stopped: false };
  $("talk").classList.add("recording");
  $("talk").disabled = false;
  showError("");
  post(`/api/hold?step=${step}`).catch(() => {});
  const problem = await mic.capture(recorder, state.max_utterance_seconds, stopRecording);
  if (problem) { showError(problem); cleanUp(); }
}

function cleanUp() {
  if (!recorder) return;
  mic.close(recorder);
  recorder = null;
  $("talk").classList.remove("recording");
}

async function stopRecording() {
  if (!recorder || recorder.stopped) return;
  recorder.stopped = true;
  const releasedAt = performance.now();
  try { await recorder.ready; } catch (e) { return; }
  if (!recorder) return;
  const { step, chunks, rate, clip } = recorder;
  cleanUp();
  const samples = mic.concatenate(chunks);
  if (samples.length < rate * 0.2) { showError("too short: hold the button while you speak"); return; }
  await sendFeedback(step, mic.encodeWav(samples, rate), releasedAt, clip.origin);
}

// The upload says how long ago (by this page's clock) the step was shown and the recording
// began: the server credits the feedback by the start of speech, not by its arrival.
async function sendFeedback(step, body, startedAt, recordedAt = null) {
  $("feedback-message").textContent = "listening…";
  const now = performance.now();
  let query = `step=${step}`;
  if (recordedAt !== null) query += `&recorded_ms_ago=${Math.max(0, Math.round(now - recordedAt))}`;
  if (shown.step === step) query += `&shown_ms_ago=${Math.max(0, Math.round(now - shown.at))}`;
  try {
    const result = await post(`/api/feedback?${query}`, body, { "Content-Type": "audio/wav" });
    showFeedback(result, performance.now() - startedAt);
  } catch (e) {
    $("feedback-message").textContent = "";
    showError(e.message);
  }
}

// What an understood intent asks of the robot, in the task's terms (its end moves up or down
// by the actions downdown, down, keep, up, upup): voicereward/language/intent.py's vocabulary.
const INTENT_WORDS = {
  praise: "that was right",
  criticism: "that was wrong",
  hold: "keep still (keep)",
  none: "not feedback for the robot",
};
const ADVICE_WORDS = {
  raise: "raise your end (up, upup)",
  lower: "lower your end (down, downdown)",
  other_way: "move the other way",
  more: "further the same way",
  less: "less far the same way",
};

// "— advice: lower your end (down, downdown)" for a correction, "— keep still (keep)" for a
// hold; whether a learner takes the advice (only a feedback learner, only feedback that was
// applied: passed the gate) is said in words too, not only by the text's colour.
function describeIntent(result, learner) {
  if (!result.intent) return { intent: "–", advice: "", used: false };
  const words = result.intent === "correction"
    ? `advice: ${ADVICE_WORDS[result.advice] || "direction not understood"}`
    : INTENT_WORDS[result.intent] || "";
  const isAdvice = result.intent === "correction" || result.intent === "hold";
  const taught = learner === "tamer" || learner === "shaping";
  let use = "";
  if (isAdvice && !result.applied) {
    use = result.reward === null ? "; not used: not understood well enough" : "; not used";
  } else if (isAdvice && taught) {
    use = "; given to the learner as advice";
  } else if (isAdvice && learner === "dqn") {
    use = "; the DQN learner takes its value only";
  }
  return { intent: result.intent, advice: `— ${words}${use}`, used: isAdvice && result.applied && taught };
}

function showFeedback(result, milliseconds) {
  $("transcript").textContent = result.transcript || "(nothing recognised)";
  const understood = describeIntent(result, state && state.learner);
  $("intent").textContent = understood.intent;
  $("advice").textContent = understood.advice;
  $("advice").className = understood.used ? "" : "unused";
  const value = $("feedback-value");
  value.textContent = formatSigned(result.reward);
  value.className = result.reward > 0 ? "positive" : result.reward < 0 ? "negative" : "";
  $("feedback-message").textContent = result.message;
  const latency = $("latency");
  latency.textContent = `shown ${Math.round(milliseconds)} ms after you let go ` +
    `(speech recognition and sentiment ${Math.round(1000 * result.seconds)} ms)`;
  latency.dataset.milliseconds = String(Math.round(milliseconds));
  const delay = $("delay");
  if (result.delay === null || result.delay === undefined) {
    delay.textContent = "";
    delete delay.dataset.seconds;
  } else {
    const credit = (result.credit || []).map((c) => `step ${c.step} ${Math.round(100 * c.weight)}%`);
    delay.textContent = `you began to speak ${result.delay.toFixed(2)} s after the step was shown` +
      (result.speech_stamp === "arrival" ? " (estimated from the upload's arrival)" : "") +
      (credit.length ? `; credited to ${credit.join(", ")}` : "");
    delay.dataset.seconds = String(result.delay);
  }
  showError("");
}

// -- wiring ---------------------------------------------------------------------------------

const talk = $("talk");
talk.addEventListener("pointerdown", (e) => { e.preventDefault(); startRecording(); });
talk.addEventListener("pointerup", stopRecording);
talk.addEventListener("pointerleave", stopRecording);
document.addEventListener("keydown", (e) => {
  if (e.code !== "Space" || e.target.tagName === "INPUT") return;
  e.preventDefault();
  if (!e.repeat) startRecording();
});
document.addEventListener("keyup", (e) => {
  if (e.code !== "Space" || e.target.tagName === "INPUT") return;
  e.preventDefault();
  stopRecording();
});
$("skip").addEventListener("click", async () => {
  if (!state || !state.waiting) return;
  try { await post(`/api/skip?step=${state.waiting.step}`); } catch (e) { showError(e.message); }
});
$("pause").addEventListener("click", async () => {
  try { await post(state && state.paused ? "/api/resume" : "/api/pause"); } catch (e) { showError(e.message); }
});
$("file-input").addEventListener("change", async (e) => {
  const file = e.target.files[0];
  e.target.value = "";
  if (!file || !state || !state.waiting) { showError("no step is waiting for feedback"); return; }
  await sendFeedback(state.waiting.step, file, performance.now());
});

poll();
