// Microphone capture shared by the live page (app.js) and the recording page (record.js).
// A plain script: it defines the global `mic`, and is loaded before each page's own script.

const mic = {
  // Opens the microphone and pushes each captured Float32Array into `chunks`.
  // Resolves to { stream, context, source, processor, rate, clip }, the parts `close`
  // releases; clip.origin becomes the performance.now() time of the first sample captured
  // (the first block's arrival less its length), once one is.
  async open(chunks) {
    const stream = await navigator.mediaDevices.getUserMedia({
      audio: { echoCancellation: false, noiseSuppression: false, autoGainControl: false },
    });
    const context = new AudioContext();
    await context.audioWorklet.addModule("/static/recorder-worklet.js");
    const source = context.createMediaStreamSource(stream);
    const processor = new AudioWorkletNode(context, "recorder");
    const clip = { origin: null };
    processor.port.onmessage = (e) => {
      if (clip.origin === null) clip.origin = performance.now() - 1000 * e.data.length / context.sampleRate;
      chunks.push(e.data);
    };
    source.connect(processor);
    processor.connect(context.destination);  // keeps the node pulled; it outputs silence
    return { stream, context, source, processor, rate: context.sampleRate, clip };
  },

  // Starts capturing into recorder.chunks and records the parts on `recorder`; recorder.ready
  // settles once the microphone is live, and `onLimit` runs just before `seconds` have passed.
  // Resolves to "" once live, or to the message to show when the microphone is unavailable.
  async capture(recorder, seconds, onLimit) {
    recorder.ready = (async () => {
      Object.assign(recorder, await mic.open(recorder.chunks));
      recorder.limit = setTimeout(onLimit, 1000 * (seconds - 0.5));
    })();
    try { await recorder.ready; return ""; } catch (e) { return `microphone unavailable: ${e.message}`; }
  },

  // Releases whatever parts of an opened capture are present, and its time limit.
  close(parts) {
    clearTimeout(parts.limit);
    if (parts.processor) { parts.processor.port.onmessage = null; parts.processor.disconnect(); }
    if (parts.source) parts.source.disconnect();
    if (parts.stream) parts.stream.getTracks().forEach((t) => t.stop());
    if (parts.context) parts.context.close();
  },

  concatenate(chunks) {
    const out = new Float32Array(chunks.reduce((n, c) => n + c.length, 0));
    let offset = 0;
    for (const c of chunks) { out.set(c, offset); offset += c.length; }
    return out;
  },

  // 16-bit PCM mono WAV at the capture rate (the server resamples to 16 kHz)
  encodeWav(samples, rate) {
    const buffer = new ArrayBuffer(44 + 2 * samples.length);
    const view = new DataView(buffer);
    const text = (offset, s) => { for (let i = 0; i < s.length; i++) view.setUint8(offset + i, s.charCodeAt(i)); };
    text(0, "RIFF"); view.setUint32(4, 36 + 2 * samples.length, true); text(8, "WAVE");
    text(12, "fmt "); view.setUint32(16, 16, true); view.setUint16(20, 1, true); view.setUint16(22, 1, true);
    view.setUint32(24, rate, true); view.setUint32(28, 2 * rate, true); view.setUint16(32, 2, true);
    view.setUint16(34, 16, true); text(36, "data"); view.setUint32(40, 2 * samples.length, true);
    samples.forEach((v, i) => view.setInt16(44 + 2 * i, Math.max(-1, Math.min(1, v)) * 32767, true));
    return new Blob([buffer], { type: "audio/wav" });
  },
};
