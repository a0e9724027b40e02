// The page's DAC (audio=browser): an AudioWorklet that plays the audio server's samples for this
// page's stream device in order, from a ring, at the AudioContext's own rate (the device runs at
// its own, DEVICE_RATE: each output sample is the device signal at a fractional device frame,
// linearly interpolated — the browser's own resampler, for a context at another rate, delays the
// sound by more than its output timestamps say).  It tells the page, whenever the mapping
// changes and every REPORT_S, which device frame (fractional) it rendered at which AudioContext
// frame (currentFrame), the fewest device frames its ring held since its last message (what the
// adaptive lead is measured by), and the device frames its output ran dry for in all: when the ring is
// empty the output plays silence and the device frames wait (an underrun: the sound stalls, and
// the audio server's clock for the device makes a discontinuity of it).
const RING_FRAMES = 1 << 17;
const RING_MASK = RING_FRAMES - 1; // a frame's place in the ring (frames are whole numbers)
const REPORT_S = 0.02;

class StreamPlayer extends AudioWorkletProcessor {
  constructor(options) {
    super();
    this.step = options.processorOptions.deviceRate / sampleRate; // device frames per output sample
    this.ring = new Float32Array(RING_FRAMES);
    this.pos = 0; // device frame (fractional) of the next output sample
    this.writeAt = 0; // one past the newest device frame received
    this.started = false;
    this.underrun = 0; // device frames
    this.since = 0;
    this.lastOffset = null;
    this.low = Infinity; // the fewest device frames left in the ring since the last message
    this.port.onmessage = (ev) => {
      const { start, samples } = ev.data; // samples: Int16Array at device times start..
      if (!this.started) { this.pos = this.writeAt = start; this.started = true; }
      const from = Math.max(start, Math.floor(this.pos)); // what is already past is late: dropped
      for (let t = from; t < start + samples.length; t++) this.ring[t & RING_MASK] = samples[t - start] / 32768;
      this.writeAt = Math.max(this.writeAt, start + samples.length);
    };
  }

  process(inputs, outputs) {
    const channels = outputs[0];
    const out = channels[0];
    const n = out.length;
    const frame = currentFrame; // the AudioContext frame of this block's first sample
    const stream = this.pos;
    if (this.started) {
      const ring = this.ring, step = this.step;
      let pos = this.pos;
      for (let i = 0; i < n; i++) {
        const k = Math.floor(pos);
        if (k + 1 >= this.writeAt) { this.underrun += step; continue; } // dry: silence, and wait
        const a = ring[k & RING_MASK], f = pos - k;
        out[i] = a + f * (ring[(k + 1) & RING_MASK] - a);
        pos += step;
      }
      this.pos = pos;
      this.low = Math.min(this.low, Math.max(0, this.writeAt - pos));
    }
    for (let c = 1; c < channels.length; c++) channels[c].set(out);
    this.since += n;
    const offset = stream - frame * this.step;
    if (this.started && (this.lastOffset === null || Math.abs(offset - this.lastOffset) > 1e-3 || this.since >= REPORT_S * sampleRate)) {
      this.port.postMessage({ frame, stream, underrun: Math.floor(this.underrun), low: this.low });
      this.lastOffset = offset;
      this.since = 0;
      this.low = Infinity;
    }
    return true;
  }
}

registerProcessor("decface-stream-player", StreamPlayer);
