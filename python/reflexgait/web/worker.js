// The walk, stepped off the page's main thread, so that drawing and stepping run side by side.
// The page sends commands in order; every command that restarts the walk carries an epoch, and
// each report names the epoch it belongs to, so the page can drop reports of a walk it has left.
import init, { Walker, frame_names } from './pkg/reflexgait_wasm.js';
import { terrainToml } from './terrain.js';

// commands that arrive while the WebAssembly loads wait for it
const early = [];
self.onmessage = e => early.push(e.data);
await init();
const HIP_X = JSON.parse(frame_names()).indexOf('hip_x');
if (HIP_X < 0) throw new Error('worker: the frame has no hip_x');

let w = null, epoch = 0, playing = true, speed = 1, until = null, last = null, timer = null;
// simulated time owed to a set speed: what one chunk could not step is carried to the next, so
// 50x is 50x while the thread keeps up (dropped, it ran at a third of that)
let owed = 0;
const kick = new MessageChannel();
kick.port1.onmessage = () => loop();

function report(frames) {
  const td = Array.from(w.last_touchdowns(8, false)), tdr = Array.from(w.last_touchdowns(8, true));
  self.postMessage({ op: 'frames', epoch, frames, time: w.time(), status: w.status(), td, tdr });
}

function schedule() {
  if (timer !== null || w === null) return;
  const atEnd = w.status() !== 'running' || (until !== null && w.time() >= until - 0.5 * w.dt());
  if (!playing || atEnd) return; // a command wakes the loop again
  // fast-forward, and a set speed that is behind, go on at once; else the page wants a few
  // frames of walk per frame
  if (speed === 'max' || owed > 0.002) { timer = 0; kick.port2.postMessage(0); } else timer = setTimeout(() => { timer = null; loop(); }, 4);
}

function loop() {
  timer = null;
  if (!w || !playing || w.status() !== 'running') return;
  const now = performance.now();
  // as on the main thread before: at most 0.1 s of wall time is caught up at once
  const wall = last === null ? 0 : Math.min((now - last) / 1000, 0.1);
  last = now;
  // at most 0.1 s of wall time owed, as the catch-up above: a slow thread falls behind, not away
  if (speed !== 'max') owed = Math.min(owed + wall * speed, 0.1 * speed);
  const dt = w.dt();
  // frames every 2 ms of walking; from 10x and at "fastest" every 10 ms (still 100 per gait
  // cycle for the plots), since taking a frame costs about a tenth of the 2 ms of stepping it
  // follows, and the page then draws a frame for every 170 ms of walking or more anyway
  const chunk = Math.max(1, Math.round((speed === 'max' || speed >= 10 ? 0.01 : 0.002) / dt));
  const t0 = w.time();
  let target = speed === 'max' ? Infinity : t0 + owed;
  if (until !== null) target = Math.min(target, until);
  // fast-forward reports every 20 ms of wall time, so that commands are taken between chunks
  const end = now + (speed === 'max' ? 20 : 8);
  const frames = [];
  while (w.status() === 'running' && w.time() < target - 0.5 * dt) {
    const left = Math.round((target - w.time()) / dt);
    if (until !== null && left <= chunk) w.run_until(target);
    else w.advance(Math.min(chunk, left));
    frames.push(w.frame());
    if (performance.now() > end) break;
  }
  if (speed !== 'max') owed = Math.max(0, owed - (w.time() - t0));
  if (frames.length) report(frames);
  schedule();
}

function restarted(m) {
  epoch = m.epoch;
  last = null;
  owed = 0;
  report([w.frame()]);
}

function handle(m) {
  switch (m.op) {
    case 'new':
      if (w) w.free();
      w = null; // until the new one stands: a failure leaves no freed walker behind
      w = m.text === undefined ? new Walker(m.controller, m.set) : Walker.from_params_text(m.controller, m.file, m.text);
      if (m.energy) w.set_energy(true);
      restarted(m);
      break;
    case 'reset': w.reset(); restarted(m); break;
    case 'set_scenario': w.set_scenario(m.file, m.text); restarted(m); break;
    case 'add_terrain': w.add_terrain(m.file, m.text); break;
    case 'add_terrain_ahead': {
      const file = `<terrain ${m.kind}>`, text = terrainToml(m.kind, w.frame()[HIP_X] + m.ahead);
      w.add_terrain(file, text);
      self.postMessage({ op: 'terrain', epoch, file, text });
      break;
    }
    case 'set_param': w.set_param(m.name, m.value); break;
    case 'push': {
      const from = w.time();
      w.push(m.fx, m.fy, m.duration);
      self.postMessage({ op: 'pushed', epoch, from, until: from + m.duration });
      break;
    }
    case 'set_energy': w.set_energy(m.on); break;
    case 'play': playing = m.on; last = null; owed = 0; break;
    case 'speed': speed = m.speed; last = null; owed = 0; break;
    case 'until': until = m.until; break;
    case 'summary': {
      // the page waits on this answer, so a failure answers too
      let json = null, error = null;
      try { json = w.summary(m.duration); } catch (e) { error = String(e.message || e); }
      self.postMessage({ op: 'summary', id: m.id, json, error });
      break;
    }
    default: throw new Error(`worker: unknown command ${m.op}`);
  }
}

function take(m) {
  try {
    handle(m);
  } catch (e) {
    // the page checks every command on its own copy first, so this is a fault, not bad input
    self.postMessage({ op: 'error', message: String(e.message || e) });
  }
  if (timer !== null && timer !== 0) { clearTimeout(timer); timer = null; }
  if (w !== null) schedule();
}

self.onmessage = e => take(e.data);
for (const m of early) take(m);
