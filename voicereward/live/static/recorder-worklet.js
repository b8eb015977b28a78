// Audio-thread half of push-to-talk: copies each block of microphone samples to the page.
// Running on the audio thread, it keeps every sample even when the page's main thread is busy.
class RecorderProcessor extends AudioWorkletProcessor {
  process(inputs) {
    const channel = inputs[0] && inputs[0][0];
    if (channel) this.port.postMessage(channel.slice(0));
    return true;
  }
}
registerProcessor("recorder", RecorderProcessor);
