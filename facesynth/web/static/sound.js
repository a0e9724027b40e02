// audio=browser: this page's AudioContext is a device of the audio server.  The gateway sends the
// device's samples ahead (binary messages: −1, the device time of the first sample, lin16); the
// worklet (stream_player.js) plays them and says which device frame it rendered at which
// AudioContext frame; AudioContext.getOutputTimestamp() says which AudioContext frame is at the
// output at a page time.  So the device frame heard at any page time is known here, from this
// page's own clocks: the face draws each frame for it (no network in the sync path), and the
// page reports it to the audio server, whose clock for the device follows.
export const SOUND_MARKER = -1;
const MAPPINGS = 64;
// The page reports the frame at its output at most this often (an underrun makes the worklet
// say more, once a render quantum; the link and the audio server need no more than this).  The
// worklet says where it is every 20 ms: a bound a little under that keeps a report for each of
// its messages, not every other one when a message comes a hair early.
const REPORT_MS = 15;
// Frames in one render quantum (the worklet renders this many at a time).
const QUANTUM = 128;

export class BrowserSound {
  constructor() {
    this.ctx = null;
    this.node = null;
    this.rate = 0;
    this.mappings = []; // {frame, stream}: device frame `stream` was rendered at context frame `frame`
    this.underrun = 0;
    this.onReport = null; // (heard, underrun) => void, at each worklet message
    this.early = []; // samples that came before the worklet was there
    this.reportedAt = -Infinity;
    // for the adaptive lead (facesynth/web/lead.py): the fewest device frames the worklet's
    // ring held since the last report, and the round trip of a report to the samples that
    // answer it
    this.low = Infinity;
    this.awaiting = null; // performance.now() of a report whose samples have not come yet
    this.rttMs = null;
    this.loading = null;
    this.outContextTime = 0;
    this.outPerformanceTime = 0; // 0: no output timestamp read yet
  }

  // The AudioContext at the output's own rate (a context at another rate is resampled by the
  // browser, with a delay its output timestamps do not count); the device at deviceRate (the
  // worklet resamples); returns the device rate to open the device at.
  open(deviceRate) {
    this.ctx = new AudioContext({ latencyHint: "interactive" });
    this.rate = deviceRate || this.ctx.sampleRate;
    this.sampleRate = this.ctx.sampleRate;
    this.step = this.rate / this.sampleRate; // device frames per context frame
    // the worklet's module is fetched and compiled while the link and the device open
    this.loading = this.ctx.audioWorklet.addModule("/static/stream_player.js");
    return this.rate;
  }

  async start() {
    await this.loading;
    this.node = new AudioWorkletNode(this.ctx, "decface-stream-player", {
      outputChannelCount: [1], processorOptions: { deviceRate: this.rate },
    });
    this.node.connect(this.ctx.destination);
    for (const m of this.early) this.node.port.postMessage(m);
    this.early = [];
    this.node.port.onmessage = (ev) => {
      const m = ev.data;
      this.readOutput();
      this.underrun = m.underrun;
      this.low = Math.min(this.low, m.low);
      const last = this.mappings[this.mappings.length - 1];
      if (!last || Math.abs(last.stream - last.frame * this.step - (m.stream - m.frame * this.step)) > 1e-3) {
        this.mappings.push({ frame: m.frame, stream: m.stream });
        if (this.mappings.length > MAPPINGS) this.mappings.shift();
      }
      const now = performance.now();
      if (this.onReport && now - this.reportedAt >= REPORT_MS) {
        this.reportedAt = now;
        const heard = this.heardAt(now);
        if (heard !== null) {
          const lowMs = Number.isFinite(this.low) ? (1000 * this.low) / this.rate : null;
          this.onReport(Math.max(0, Math.floor(heard)), this.underrun, {
            latency_ms: this.latencyMs, low_ms: lowMs, rtt_ms: this.rttMs,
          });
          this.low = Infinity;
          if (this.awaiting === null) this.awaiting = now;
        }
      }
    };
    if (this.ctx.state !== "running") await this.ctx.resume().catch(() => {});
  }

  get running() { return this.ctx !== null && this.ctx.state === "running" && this.mappings.length > 0; }

  // A sound message from the gateway: hand its samples to the worklet.
  samples(buf) {
    if (this.awaiting !== null) { this.rttMs = performance.now() - this.awaiting; this.awaiting = null; }
    const start = new Float64Array(buf, 0, 2)[1];
    const samples = new Int16Array(buf, 16);
    if (this.node) this.node.port.postMessage({ start, samples }, [buf]);
    else this.early.push({ start, samples });
  }

  // The output's timestamp (which AudioContext time is at the output at which page time), read
  // once per worklet message (every 20 ms), not per frame: the frame path only extrapolates
  // from it at the context's rate (what getOutputTimestamp's own answer needs done anyway).
  readOutput() {
    if (!this.ctx) return;
    const ts = this.ctx.getOutputTimestamp();
    this.outContextTime = ts.contextTime;
    this.outPerformanceTime = ts.performanceTime;
  }

  // The AudioContext frame at the output at page time ms (performance.now() scale).
  contextFrameAt(ms) {
    const rate = this.sampleRate;
    if (!this.outPerformanceTime) {
      // no output timestamp yet: the context time less the latencies it states
      return (this.ctx.currentTime - (this.ctx.outputLatency || 0) - (this.ctx.baseLatency || 0)) * rate;
    }
    return (this.outContextTime + (ms - this.outPerformanceTime) / 1000) * rate;
  }

  // The device frame heard at page time ms (fractional), or null before any sound.
  heardAt(ms) {
    if (!this.ctx || !this.mappings.length) return null;
    const c = this.contextFrameAt(ms);
    let m = this.mappings[0];
    for (const x of this.mappings) { if (x.frame <= c) m = x; else break; }
    return Math.max(0, m.stream + (c - m.frame) * this.step);
  }

  get outputLatencyMs() {
    if (!this.ctx) return null;
    return 1000 * ((this.ctx.outputLatency || 0) + (this.ctx.baseLatency || 0));
  }

  // The samples the worklet has rendered that are not yet heard (ms): the output latency and
  // one render quantum.
  get latencyMs() {
    if (!this.ctx) return null;
    return this.outputLatencyMs + (1000 * QUANTUM) / this.ctx.sampleRate;
  }

  close() { if (this.ctx) this.ctx.close().catch(() => {}); this.ctx = null; }
}
