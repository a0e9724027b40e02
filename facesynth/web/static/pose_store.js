// The poses the gateway sends (facesynth/web/poses.py): per slot of device time, a header of
// 7 float64 (device time, utterance id or −1, T0, local samples or NaN, rate, aperture, blink)
// and the mesh's nodes as float32 (x, y) pairs.  Each slot is decoded once, as it comes: views
// into the message's own bytes, nothing copied; a frame only interpolates between the two
// slots around its device time, into storage made once.
export const POSE_HEADER_DOUBLES = 7;

export class PoseStore {
  constructor() {
    this.poses = []; // sorted by device time: {time, utterance, t0, aperture, nodes}
    // what at() returns: the same object every frame, its nodes filled in place
    this.mixed = { nodes: null, aperture: 0, utterance: null, t0: 0, time: 0 };
  }

  clear() { this.poses = []; }

  get length() { return this.poses.length; }

  // A binary message of one or more poses, each `size` bytes (a multiple of 8: the views need
  // their float64 header aligned).
  addMessage(buf, size) {
    for (let at = 0; at + size <= buf.byteLength; at += size) {
      const h = new Float64Array(buf, at, POSE_HEADER_DOUBLES);
      this.add({
        time: h[0], utterance: h[1] < 0 ? null : h[1], t0: h[2], aperture: h[5],
        nodes: new Float32Array(buf, at + POSE_HEADER_DOUBLES * 8, (size - POSE_HEADER_DOUBLES * 8) / 4),
      });
    }
  }

  // One pose; a newer pose of a slot replaces the older.
  add(p) {
    const poses = this.poses;
    let lo = 0, hi = poses.length;
    while (lo < hi) { const mid = (lo + hi) >> 1; if (poses[mid].time < p.time) lo = mid + 1; else hi = mid; }
    if (lo < poses.length && poses[lo].time === p.time) poses[lo] = p; else poses.splice(lo, 0, p);
  }

  // The face at device time d: the two slots around it interpolated (the articulation → node
  // map is affine, so this is eq. 1's straight line), or the nearest where d is outside them
  // (its .time says which device time the face shows: d, or that slot's — poses that came too
  // late for d show an earlier moment, and the frame log says so); null when there are none.
  // The result is overwritten by the next call.
  at(d) {
    const poses = this.poses;
    let lo = 0, hi = poses.length;
    while (lo < hi) { const mid = (lo + hi) >> 1; if (poses[mid].time <= d) lo = mid + 1; else hi = mid; }
    const a = poses[lo - 1], b = poses[lo];
    if (!a && !b) return null;
    const out = this.mixed;
    if (!a || !b) {
      const p = a || b;
      out.nodes = p.nodes; out.aperture = p.aperture; out.utterance = p.utterance; out.t0 = p.t0;
      out.time = p.time;
      return out;
    }
    const n = a.nodes.length;
    if (!out.own || out.own.length !== n) out.own = new Float32Array(n);
    const s = (d - a.time) / (b.time - a.time), an = a.nodes, bn = b.nodes, m = out.own;
    for (let i = 0; i < n; i++) m[i] = an[i] + s * (bn[i] - an[i]);
    const near = s < 0.5 ? a : b;
    out.nodes = m;
    out.aperture = a.aperture + s * (b.aperture - a.aperture);
    out.utterance = near.utterance;
    out.t0 = near.t0;
    out.time = d;
    return out;
  }

  // Forget the slots more than `keep` device frames before d (two always stay).
  prune(d, keep) {
    const poses = this.poses;
    let k = 0;
    while (poses.length - k > 2 && poses[k + 1].time < d - keep) k++;
    if (k) poses.splice(0, k);
  }
}
