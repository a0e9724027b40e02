// The DECface page: the face drawn for the device time at which each frame is on screen.
// The face's science is the gateway's (Python): it sends node positions per slot of device
// time, ahead; the page interpolates the two slots around each frame's device time and draws
// the mesh (face_view.js).  Two modes (?audio=): "server", the sound plays on the audio
// server's device and the page estimates its clock's offset to that device's clock by round
// trips (clock.js); "browser" (the default for a page from another host), this page's
// AudioContext is the sound device and the device time is read from it (sound.js).
import { DeviceClock } from "./clock.js";
import { FaceView, loadMesh } from "./face_view.js";
import { BrowserSound, SOUND_MARKER } from "./sound.js";

// A frame drawn in a requestAnimationFrame callback is taken to be on screen one display
// refresh (at 60 Hz) after the callback's timestamp: the display delay this page assumes.
export const DISPLAY_DELAY_MS = 1000 / 60;
const FRAME_LOG_MAX = 100000;
const POSE_HEADER_DOUBLES = 7;
const PROTOCOL_CONTEXT = "decface-auth\0";

const $ = (id) => document.getElementById(id);
const status = (line) => { $("status").textContent = line; };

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
let poses = []; // sorted by device time
let view = null;
let ws = null;
let hello = null;
let nextId = 1;
const pending = new Map();
const frames = [];
let lastDrawn = null;
let retryMs = 500;
let readyResolve;
const ready = new Promise((resolve) => { readyResolve = resolve; });
// The page's start-up, step by step (performance.now() ms from the navigation's start): what
// window.decface.startup() says, so that what is on the path to ready can be seen.
const startup = { module: performance.now() };
const mark = (name) => { if (!(name in startup)) startup[name] = performance.now(); };

function unpackPose(buf) {
  const h = new Float64Array(buf, 0, POSE_HEADER_DOUBLES);
  return {
    time: h[0], utterance: h[1] < 0 ? null : h[1], t0: h[2], local: h[3], rate: h[4],
    aperture: h[5], blink: h[6], nodes: new Float32Array(buf, POSE_HEADER_DOUBLES * 8),
  };
}

function addPose(p) {
  let lo = 0, hi = poses.length;
  while (lo < hi) { const mid = (lo + hi) >> 1; if (poses[mid].time < p.time) lo = mid + 1; else hi = mid; }
  if (lo < poses.length && poses[lo].time === p.time) poses[lo] = p; else poses.splice(lo, 0, p);
}

function bracket(d) {
  // the last pose at or before d and the one after it
  let lo = 0, hi = poses.length;
  while (lo < hi) { const mid = (lo + hi) >> 1; if (poses[mid].time <= d) lo = mid + 1; else hi = mid; }
  return [poses[lo - 1] || null, poses[lo] || null];
}

const mixed = { nodes: null };
function poseAt(d) {
  const [a, b] = bracket(d);
  if (!a && !b) return null;
  if (!a || !b) return a || b;
  const s = (d - a.time) / (b.time - a.time);
  if (!mixed.nodes || mixed.nodes.length !== a.nodes.length) mixed.nodes = new Float32Array(a.nodes.length);
  for (let i = 0; i < a.nodes.length; i++) mixed.nodes[i] = a.nodes[i] + s * (b.nodes[i] - a.nodes[i]);
  const near = s < 0.5 ? a : b;
  return { nodes: mixed.nodes, aperture: a.aperture + s * (b.aperture - a.aperture), utterance: near.utterance, t0: near.t0 };
}

// The device time (frames) heard at page time ms, and the device's rate; null when unknown.
function deviceTimeAt(ms) {
  if (MODE === "browser") {
    let d = sound && sound.running ? sound.heardAt(ms) : null;
    if (d === null) return null;
    // the device time never runs back (an underrun stalls the sound: the face holds with it)
    if (lastHeard !== null && d < lastHeard) d = lastHeard;
    lastHeard = d;
    return [d, sound.rate];
  }
  return clock.ready ? [clock.deviceTime(ms), clock.rate] : null;
}

let held = false; // window.decface.hold(true): no frame drawn, the face stays as last drawn
function frame(ts) {
  requestAnimationFrame(frame);
  if (!view || held) return;
  const shownMs = ts + DISPLAY_DELAY_MS;
  const at = deviceTimeAt(shownMs);
  if (!at) return;
  const [d, rate] = at;
  const pose = poseAt(d);
  if (!pose) return;
  view.draw(pose.nodes);
  const speaking = pose.utterance !== null && d >= pose.t0;
  frames.push({
    time_ms: performance.timeOrigin + shownMs,
    utterance: speaking ? pose.utterance : null,
    local_s: speaking ? (d - pose.t0) / rate : null,
    aperture: pose.aperture,
  });
  if (frames.length > FRAME_LOG_MAX) frames.splice(0, frames.length - FRAME_LOG_MAX);
  if (lastDrawn === null) { lastDrawn = ts; mark("frame"); maybeReady(); }
  while (poses.length > 2 && poses[1].time < d - rate) poses.shift();
}

function maybeReady() {
  const clockReady = MODE === "browser" ? sound !== null && sound.running : clock.ready;
  if (hello && view && clockReady && lastDrawn !== null) {
    mark("ready");
    readyResolve(true);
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
    const size = hello ? hello.pose_bytes : ev.data.byteLength;
    mark("poses");
    for (let at = 0; at + size <= ev.data.byteLength; at += size) addPose(unpackPose(ev.data.slice(at, at + size)));
    return;
  }
  const msg = JSON.parse(ev.data);
  switch (msg.type) {
    case "challenge": prove(msg.nonce, msg.protocol); break;
    case "hello":
      mark("hello");
      hello = msg; retryMs = 500; $("token-row").hidden = true;
      fillVoices(msg.voices, msg.default_voice);
      if (MODE === "browser") { poses = []; openSound(); } else { pings = 0; clearTimeout(pingTimer); ping(); }
      showStatus(); maybeReady();
      break;
    case "pong":
      clock.add(msg.t, performance.now(), msg.device_time, msg.rate);
      if (clock.ready) mark("clock");
      maybeReady();
      break;
    case "epoch": if (MODE !== "browser") { poses = []; clock.reset(); pings = 0; clearTimeout(pingTimer); ping(); } break;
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
    if (sound) { sound.close(); sound = null; soundInfo = null; poses = []; lastHeard = null; }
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
      maybeReady();
    };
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
  frameLog: () => frames.slice(),
  // for tests that look at the picture: hold(true) draws no more frames (the face stays as the
  // frame log's last frame shows it; the sound plays on), hold(false) draws again
  hold: (on = true) => { held = Boolean(on); return frames.length; },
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
  mark("view");
  requestAnimationFrame(frame);
  maybeReady();
}).catch((err) => status(`cannot load the face: ${err.message}`));
