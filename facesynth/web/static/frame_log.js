// What the page drew, kept in storage made once (a frame appends numbers, allocates nothing):
// the frame log of window.decface.frameLog(), and where each frame's time went
// (window.decface.frameStats()), for the tests and the benchmarks.

// The frame log: the last `capacity` frames drawn, a ring of columns.
export class FrameLog {
  constructor(capacity) {
    this.capacity = capacity;
    this.time = new Float64Array(capacity); // ms: timeOrigin + when the frame is on screen
    this.utterance = new Float64Array(capacity); // NaN: silent
    this.local = new Float64Array(capacity); // s of the utterance shown; NaN: silent
    this.aperture = new Float64Array(capacity);
    this.count = 0; // frames logged in all
  }

  push(timeMs, utterance, localS, aperture) {
    const k = this.count % this.capacity;
    this.time[k] = timeMs;
    this.utterance[k] = utterance === null ? NaN : utterance;
    this.local[k] = localS === null ? NaN : localS;
    this.aperture[k] = aperture;
    this.count++;
  }

  // The frames kept, oldest first: [{time_ms, utterance, local_s, aperture}].
  entries() {
    const n = Math.min(this.count, this.capacity), out = new Array(n);
    for (let i = 0; i < n; i++) {
      const k = (this.count - n + i) % this.capacity;
      const u = this.utterance[k], l = this.local[k];
      out[i] = {
        time_ms: this.time[k], utterance: Number.isNaN(u) ? null : u,
        local_s: Number.isNaN(l) ? null : l, aperture: this.aperture[k],
      };
    }
    return out;
  }
}

// Where a frame's time goes: for each stage, the milliseconds (performance.now()) it took,
// summed and the most; the gaps between frames drawn (rAF timestamps) in a ring, to say how
// steady the rate is.  reset() starts a new measurement.
const GAPS = 4096;

export class FrameStats {
  constructor(stages, refreshMs) {
    this.stages = stages;
    this.refreshMs = refreshMs;
    this.sum = new Float64Array(stages.length);
    this.max = new Float64Array(stages.length);
    this.gaps = new Float64Array(GAPS);
    this.reset();
  }

  reset() {
    this.sum.fill(0); this.max.fill(0);
    this.frames = 0; this.nGaps = 0; this.last = null; this.since = performance.now();
  }

  // stage i took ms
  add(i, ms) {
    this.sum[i] += ms;
    if (ms > this.max[i]) this.max[i] = ms;
  }

  // a frame drawn in the rAF callback of timestamp ts
  frame(ts) {
    if (this.last !== null) this.gaps[this.nGaps++ % GAPS] = ts - this.last;
    this.last = ts;
    this.frames++;
  }

  // {frames, seconds, fps, stages: {name: {mean_ms, max_ms}}, gap_ms: {median, p95, max},
  //  late: the share of gaps longer than 1.5 refreshes (a refresh, or more, missed)}
  summary() {
    const seconds = (performance.now() - this.since) / 1000;
    const stages = {};
    this.stages.forEach((name, i) => {
      stages[name] = { mean_ms: this.frames ? this.sum[i] / this.frames : null, max_ms: this.max[i] };
    });
    const n = Math.min(this.nGaps, GAPS);
    const gaps = Array.from(this.gaps.subarray(0, n)).sort((a, b) => a - b);
    const q = (p) => (n ? gaps[Math.min(n - 1, Math.floor(p * n))] : null);
    const late = gaps.filter((g) => g > 1.5 * this.refreshMs).length;
    return {
      frames: this.frames, seconds, fps: this.frames / seconds, stages,
      gap_ms: { median: q(0.5), p95: q(0.95), max: n ? gaps[n - 1] : null },
      late: n ? late / n : null,
    };
  }
}
