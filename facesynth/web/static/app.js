// The DECface page: the face drawn for the device time at which each frame is on screen.
// The face's science is the gateway's (Python): it sends node positions per slot of device
// time, ahead; the page interpolates the two slots around each frame's device time and draws
// the mesh (face_view.js).  Two modes (?audio=): "server", the sound plays on the audio
// server's device and the page estimates its clock's offset to that device's clock by round
// trips (clock.js); "browser" (the default for a page from another host), this page's
// AudioContext is the sound device and the device time is read from it (sound.js).
import { DeviceClock } from "./clock.js";
import { FaceView, loadMesh } from "./face_view.js";
import { FrameLog, FrameStats } from "./frame_log.js";
import { PoseStore } from "./pose_store.js";
import { BrowserSound, SOUND_MARKER } from "./sound.js";

// A frame drawn in a requestAnimationFrame callback is taken to be on screen one display
// refresh (at 60 Hz) after the callback's timestamp: the display delay this page assumes.
export const DISPLAY_DELAY_MS = 1000 / 60;
const FRAME_LOG_MAX = 100000;
const PROTOCOL_CONTEXT = "decface-auth\0";

const $ = (id) => document.getElementById(id);
// the status line is written only when it changes (a write is a layout)
let statusLine = null;
const status = (line) => { if (line !== statusLine) { statusLine = line; $("status").textContent = line; } };

const LOOPBACK = /^(localhost|127\.\d+\.\d+\.\d+|\[::1\])$/;
const params = new URLSearchParams(location.search);
const MODE = params.get("audio") || (LOOPBACK.test(location.hostname) ? "server" : "browser");
const clock = new DeviceClock();
let sound = null; // browser mode: the page's sound device
let soundInfo = null;
// The page's device rate (?rate=HZ: another): ttsd's own, so nothing is resampled on the way
// but in the worklet, to the AudioContext's rate.
const DEVICE_RATE = 16000;
let lastHeard = null; // the device time of the last frame drawn (browser mode)
const poses = new PoseStore();
let view = null;
let ws = null;
let hello = null;
let nextId = 1;
const pending = new Map();
const frames = new FrameLog(FRAME_LOG_MAX);
// where each frame's time goes (window.decface.frameStats()): the device time, the pose
// interpolated, the mesh drawn, the frame logged; and "poses", the decoding of pose messages
// (per frame drawn)
const STAGES = ["clock", "pose", "draw", "log", "poses"];
const stats = new FrameStats(STAGES, DISPLAY_DELAY_MS);
let lastDrawn = null;
let retryMs = 500;
let readyResolve;
const ready = new Promise((resolve) => { readyResolve = resolve; });
// The page's start-up, step by step (performance.now() ms from the navigation's start): what
// window.decface.startup() says, so that what is on the path to ready can be seen.
const startup = { module: performance.now() };
const mark = (name) => { if (!(name in startup)) startup[name] = performance.now(); };

// The device time (frames, fractional) heard at page time ms; null when unknown.  Server mode:
// the clock's offset, estimated at each pong, not here.
function deviceTimeAt(ms) {
  if (MODE === "browser") {
    let d = sound && sound.running ? sound.heardAt(ms) : null;
    if (d === null) return null;
    // the device time never runs back (an underrun stalls the sound: the face holds with it)
    if (lastHeard !== null && d < lastHeard) d = lastHeard;
    lastHeard = d;
    return d;
  }
  return clock.ready ? clock.deviceTime(ms) : null;
}

let held = false; // window.decface.hold(true): no frame drawn, the face stays as last drawn
const deviceRate = () => (MODE === "browser" ? sound.rate : clock.rate);

// One frame: nothing in it allocates, parses or touches the layout.  A callback that runs a
// refresh or more after its frame began (a busy main thread: many pages on few cores) misses
// that frame: what it draws is on screen that many refreshes later, and is drawn for then.
function frame(ts) {
  requestAnimationFrame(frame);
  if (!view || held) return;
  const t0 = performance.now();
  const shownMs = ts + DISPLAY_DELAY_MS * (1 + Math.max(0, Math.floor((t0 - ts) / DISPLAY_DELAY_MS)));
  const d = deviceTimeAt(shownMs);
  if (d === null) return;
  const t1 = performance.now();
  const pose = poses.at(d);
  if (!pose) return;
  const t2 = performance.now();
  view.draw(pose.nodes);
  const t3 = performance.now();
  const rate = deviceRate();
  // the moment the face drawn shows: d, or the nearest slot's where the poses for d are missing
  const speaking = pose.utterance !== null && pose.time >= pose.t0;
  frames.push(performance.timeOrigin + shownMs, speaking ? pose.utterance : null,
    speaking ? (pose.time - pose.t0) / rate : null, pose.aperture);
  poses.prune(d, rate);
  const t4 = performance.now();
  stats.add(0, t1 - t0); stats.add(1, t2 - t1); stats.add(2, t3 - t2); stats.add(3, t4 - t3);
  stats.frame(ts);
  if (lastDrawn === null) { lastDrawn = ts; mark("frame"); maybeReady(); }
}

let isReady = false;
function maybeReady() {
  const clockReady = MODE === "browser" ? sound !== null && sound.running : clock.ready;
  if (hello && view && clockReady && lastDrawn !== null) {
    mark("ready");
    readyResolve(true);
    isReady = true;
    showStatus();
  }
}

function showStatus() {
  if (!hello) return;
  if (MODE === "browser") {
    const lat = sound ? sound.outputLatencyMs : null;
    status(`connected: gateway, ttsd ${hello.ttsd ? "yes" : "no"}; the sound plays in this browser ` +
      (soundInfo ? `(audio server device ${soundInfo.device} at ${soundInfo.rate} Hz` +
        `${lat !== null ? `, output latency ${lat.toFixed(1)} ms` : ""})` : "(opening its device)") +
      `${sound && sound.ctx && sound.ctx.state !== "running" ? "; press Speak to start the sound" : ""}; ${view ? view.kind : ""}`);
    return;
  }
  const best = clock.best;
  status(`connected: gateway, ttsd ${hello.ttsd ? "yes" : "no"}, audio server device ${hello.device} ` +
    `at ${hello.rate} Hz (the sound plays there); clock offset by round trip ${best ? best.rtt.toFixed(1) : "?"} ms; ${view ? view.kind : ""}`);
}

function send(msg) { if (ws && ws.readyState === WebSocket.OPEN) ws.send(JSON.stringify(msg)); }

function request(msg) {
  const id = nextId++;
  return new Promise((resolve, reject) => {
    pending.set(id, { resolve, reject });
    if (!ws || ws.readyState !== WebSocket.OPEN) { pending.delete(id); reject(new Error("not connected")); return; }
    send({ ...msg, id });
  });
}

let pingTimer = null;
let pings = 0;
function ping() {
  pings++;
  send({ op: "ping", id: nextId++, t: performance.now() });
  // the first estimate from 4 rounds 2 ms apart (the fastest kept), then more in the background
  pingTimer = setTimeout(ping, pings < 4 ? 2 : pings < 8 ? 10 : pings < 20 ? 100 : 1000);
}

async function prove(nonceHex, protocol) {
  const token = decodeURIComponent((location.hash.match(/token=([^&]+)/) || [])[1] || "") || $("token").value;
  if (!token) {
    $("token-row").hidden = false;
    status("this gateway wants its token: type it and press Connect");
    return;
  }
  if (!crypto.subtle) { status("proving the token needs a secure page (https: the gateway's --tls-cert)"); return; }
  const enc = new TextEncoder();
  const key = await crypto.subtle.importKey("raw", enc.encode(token), { name: "HMAC", hash: "SHA-256" }, false, ["sign"]);
  const nonce = new Uint8Array(nonceHex.match(/../g).map((h) => parseInt(h, 16)));
  const head = enc.encode(PROTOCOL_CONTEXT + protocol + "\0");
  const message = new Uint8Array(head.length + nonce.length);
  message.set(head); message.set(nonce, head.length);
  const proof = new Uint8Array(await crypto.subtle.sign("HMAC", key, message));
  send({ op: "auth", proof: Array.from(proof, (b) => b.toString(16).padStart(2, "0")).join("") });
}

function onMessage(ev) {
  if (typeof ev.data !== "string") {
    if (ev.data.byteLength >= 16 && new Float64Array(ev.data, 0, 1)[0] === SOUND_MARKER) {
      mark("sound");
      if (sound) sound.samples(ev.data);
      return;
    }
    // browser mode: only the page's own device's poses (the link's first ones, sent before
    // the page asked for its device, are the server device's)
    if (MODE === "browser" && soundInfo === null) return;
    // one or more poses, each hello.pose_bytes long
    const t = performance.now();
    mark("poses");
    poses.addMessage(ev.data, hello ? hello.pose_bytes : ev.data.byteLength);
    stats.add(4, performance.now() - t);
    return;
  }
  const msg = JSON.parse(ev.data);
  switch (msg.type) {
    case "challenge": prove(msg.nonce, msg.protocol); break;
    case "hello":
      mark("hello");
      hello = msg; retryMs = 500; $("token-row").hidden = true;
      fillVoices(msg.voices, msg.default_voice);
      if (MODE === "browser") { poses.clear(); openSound(); } else { pings = 0; clearTimeout(pingTimer); ping(); }
      showStatus(); maybeReady();
      break;
    case "pong":
      clock.add(msg.t, performance.now(), msg.device_time, msg.rate);
      if (clock.ready) mark("clock");
      maybeReady();
      break;
    case "epoch": if (MODE !== "browser") { poses.clear(); clock.reset(); pings = 0; clearTimeout(pingTimer); ping(); } break;
    case "status": status(msg.line); break;
    case "said": case "stopped": case "error": case "audio": {
      const p = pending.get(msg.id);
      if (!p) { if (msg.type === "error") status(msg.message); break; }
      pending.delete(msg.id);
      if (msg.type === "error") { status(`refused: ${msg.message}`); p.reject(new Error(msg.message)); } else p.resolve(msg);
      break;
    }
  }
}

function connect() {
  const url = `${location.protocol === "https:" ? "wss" : "ws"}://${location.host}/link`;
  ws = new WebSocket(url);
  ws.binaryType = "arraybuffer";
  ws.onopen = () => mark("link");
  ws.onmessage = onMessage;
  ws.onclose = (ev) => {
    clearTimeout(pingTimer);
    if (sound) { sound.close(); sound = null; soundInfo = null; poses.clear(); lastHeard = null; }
    hello = null;
    for (const p of pending.values()) p.reject(new Error("the link closed"));
    pending.clear();
    const why = ev.reason ? ` (${ev.reason})` : "";
    if (ev.code === 1008 && /token/.test(ev.reason)) {
      $("token-row").hidden = false;
      status(`refused${why}: type the token and press Connect`);
      return;
    }
    status(`lost the gateway${why}; reconnecting`);
    setTimeout(connect, retryMs);
    retryMs = Math.min(5000, retryMs * 2);
  };
}

// The face's first drawing has been presented (its stall is over): browser mode starts the
// sound after it, so that no dry spell opens the device's clock.
let viewWarmed;
// (A page that draws no frames, in a background tab, starts its sound after WARM_WAIT_MS.)
const WARM_WAIT_MS = 500;
const viewWarm = new Promise((resolve) => { viewWarmed = resolve; });

// Browser mode: this page's AudioContext and its worklet's module, made at once (while the link
// and the device open, not after them).
let early = null;
function makeSound() {
  const s = new BrowserSound(); // takes the samples that come before it is started
  const rate = s.open(Number(params.get("rate")) || DEVICE_RATE);
  return { s, rate };
}

// Browser mode: ask the gateway for this page's device, then play what it sends.
async function openSound() {
  const { s, rate } = early || makeSound();
  early = null;
  sound = s;
  try {
    const info = await request({ op: "audio", rate, latency_ms: s.latencyMs });
    mark("device");
    soundInfo = info;
    s.onReport = (heard, underrun, measured) => {
      const msg = { op: "heard", heard, underrun };
      for (const [k, v] of Object.entries(measured)) if (v !== null && Number.isFinite(v)) msg[k] = Math.min(v, 10000);
      send(msg);
      // until ready only: the status line it writes names the output latency, which moves
      // with nearly every report (a layout and a repaint of the line, 50 times a second)
      if (!isReady) maybeReady();
    };
    await viewWarm;
    await s.start();
    mark("worklet");
    soundInfo = info;
    showStatus();
  } catch (err) {
    status(`no sound in this browser: ${err.message}`);
  }
}

function fillVoices(voices, dflt) {
  const sel = $("voice");
  if (sel.options.length) return;
  for (const v of voices || []) {
    const o = document.createElement("option");
    o.value = o.textContent = v;
    if (v === dflt) o.selected = true;
    sel.appendChild(o);
  }
}

function say(text, opts = {}) {
  const msg = { op: "say", text };
  if (opts.voice) msg.voice = opts.voice;
  if (opts.rate !== undefined && opts.rate !== null) msg.rate = Number(opts.rate);
  return request(msg);
}

$("speech").addEventListener("submit", (ev) => {
  ev.preventDefault();
  if (sound && sound.ctx && sound.ctx.state !== "running") sound.ctx.resume().then(showStatus);
  say($("text").value, { voice: $("voice").value || undefined, rate: $("rate").value || undefined })
    .catch((err) => status(`not spoken: ${err.message}`));
});
$("stop").addEventListener("click", () => { request({ op: "stop" }).catch(() => {}); });
$("token-send").addEventListener("click", () => { if (ws) ws.close(); connect(); });

window.decface = {
  ready,
  say,
  stop: () => request({ op: "stop" }),
  frameLog: () => frames.entries(),
  // frames drawn so far, and where their time went since the last reset
  frameCount: () => frames.count,
  frameStats: (opts = {}) => { const s = stats.summary(); if (opts.reset) stats.reset(); return s; },
  // for tests that look at the picture: hold(true) draws no more frames (the face stays as the
  // frame log's last frame shows it; the sound plays on), hold(false) draws again
  hold: (on = true) => { held = Boolean(on); return frames.count; },
  startup: () => ({ ...startup }),
  displayDelayMs: DISPLAY_DELAY_MS,
  audio: MODE,
  // browser mode: the device frame heard at time_ms (timeOrigin + now), the underrun frames so
  // far, the device's rate and the AudioContext's
  soundState: () => {
    if (!sound) return null;
    const now = performance.now();
    return { time_ms: performance.timeOrigin + now, heard: sound.heardAt(now), underrun: sound.underrun, rate: sound.rate, contextRate: sound.ctx ? sound.ctx.sampleRate : null, outputLatencyMs: sound.outputLatencyMs, device: soundInfo ? soundInfo.device : null };
  },
};

connect(); // the link first: the gateway's answer takes longest to come
if (MODE === "browser") early = makeSound();
loadMesh().then((mesh) => {
  mark("mesh");
  view = new FaceView($("face"), mesh);
  // the rest face drawn once, at once: the shaders' compiling and the textures' upload, the
  // page's longest stall, come now and are presented with the next frame, before the sound
  // starts (browser mode: the worklet waits for it, openSound), not in its first second
  view.draw(Float32Array.from(mesh.rest.flat()));
  mark("view");
  requestAnimationFrame(() => requestAnimationFrame(() => { mark("warm"); viewWarmed(); }));
  setTimeout(viewWarmed, WARM_WAIT_MS);
  requestAnimationFrame(frame);
  maybeReady();
}).catch((err) => { viewWarmed(); status(`cannot load the face: ${err.message}`); });
