// The live walker: the reflexgait core in WebAssembly, stepped in a Web Worker (worker.js) while
// this thread draws from requestAnimationFrame.
// URL options: ?controller=&set=&speed=(0.1..50|max)&until=<s> (stop at that simulated time)
// &energy=1 (integrate metabolic energy, as `reflexgait simulate` does).
import init, { Walker, catalog, frame_names } from './pkg/reflexgait_wasm.js';
import { Scene } from './draw.js';
import { CycleRecorder, cyclePlot, seriesPlot } from './plots.js';

const $ = id => document.getElementById(id);
const url = new URLSearchParams(location.search);
// a message of the last action, and after it what holds for the whole page (no human bands)
let lasting = '';
const note = msg => { $('note').textContent = [msg, lasting].filter(Boolean).join('; '); };

async function fetchJson(path, fallback) {
  try {
    const r = await fetch(path);
    return r.ok ? await r.json() : fallback;
  } catch (e) {
    return fallback;
  }
}

await init();
const CAT = JSON.parse(catalog());
const NAMES = JSON.parse(frame_names());
const IX = Object.fromEntries(NAMES.map((n, i) => [n, i]));
const viewer = await fetchJson('viewer.json', { mode: 'live' });
const human = await fetchJson('humandata.json', { available: false });

// clinical angle = offset - interior angle, the table of reflexgait.analysis
const CLIN = human.clinical || {
  ankle_dorsiflexion: ['phi_ankle', 90], knee_flexion: ['phi_knee', 180], hip_flexion: ['phi_hip', 180],
};
const DEG = 180 / Math.PI;

const state = {
  walker: null, controller: null, set: null, frame: null,
  base: {}, lastTick: null,
  intervals: [], firstFrameMs: null, series: [], cycles: new CycleRecorder(), replay: null,
};
// what the stepping needs to know goes to the worker as soon as it is set (also from a test or
// the console: `window.reflexgait.state.until = 10`)
let worker = null; // live mode only (setupLive)
const toWorker = m => { if (worker) worker.postMessage(m); };
for (const [key, op, init] of [['playing', 'play', true], ['speed', 'speed', 1], ['until', 'until', null]]) {
  let v = init;
  Object.defineProperty(state, key, {
    enumerable: true,
    get: () => v,
    set: x => { v = x; toWorker(op === 'play' ? { op, on: x } : { op, [key]: x }); },
  });
}

function sampleOf(f) {
  const s = { t: f[IX.time], grf: f[IX.grf_y_r] / state.bodyWeight };
  for (const [name, [ch, off]] of Object.entries(CLIN)) s[name] = off - DEG * f[IX[`${ch}_r`]];
  return s;
}

function record(f) {
  // a live walk's cycles begin at the core's touchdowns, a replay's where its recorded force rises
  if (state.replay) state.cycles.add(sampleOf(f), f[IX.grf_y_r] > 0);
  else state.cycles.addAt(sampleOf(f), state.walker.touchdowns_right());
  const t = f[IX.time], s = state.series;
  if (!s.length) state.x0 = f[IX.x_com]; // the walk's start: the series itself keeps only the last 30-40 s
  if (!s.length || t - s[s.length - 1].t >= 0.02) {
    // 2 s moving mean of the trunk speed, from the COM travel
    let j = s.length - 1;
    while (j > 0 && t - s[j].t < 2.0) j--;
    const mean = s.length && t - s[j].t > 0.5 ? (f[IX.x_com] - s[j].x) / (t - s[j].t) : null;
    // cadence over the last six steps, looked up every 0.25 s
    const prev = s.length ? s[s.length - 1] : null;
    const cad = prev && t - prev.cadT < 0.25 ? prev.cad : cadence();
    s.push({ t, v: f[IX.v_com], x: f[IX.x_com], mean, cad, cadT: prev && t - prev.cadT < 0.25 ? prev.cadT : t });
    if (s.length > 2000) s.splice(0, s.length - 1500);
  }
}

// ---------------------------------------------------------------- live mode

// The page's view of the walk in the worker: what it reads (time, status, touchdowns) is the
// worker's latest report; what it changes is checked on a copy here first, which never steps and
// also answers what needs no stepping (parameters, ground, exported TOML), then sent on.
class LiveWalker {
  constructor(spec) {
    this.copy = spec.text === undefined ? new Walker(spec.controller, spec.set) : Walker.from_params_text(spec.controller, spec.file, spec.text);
    if (spec.energy) this.copy.set_energy(true);
    this.t = 0; this.st = 'running'; this.td = []; this.tdr = [];
    this.epoch = ++LiveWalker.epoch;
    // the ground's own epoch: a reset keeps the terrain added to it, a scenario replaces it
    this.groundEpoch = this.epoch;
    toWorker({ op: 'new', epoch: this.epoch, ...spec });
  }
  restarted(m) {
    this.epoch = ++LiveWalker.epoch;
    this.t = 0; this.st = 'running'; this.td = []; this.tdr = [];
    toWorker({ ...m, epoch: this.epoch });
  }
  take(m) {
    if (m.epoch !== this.epoch) return false; // a report of a walk left since
    this.t = m.time; this.st = m.status; this.td = m.td; this.tdr = m.tdr;
    return true;
  }
  time() { return this.t; }
  status() { return this.st; }
  touchdowns() { return this.td; }
  touchdowns_right() { return this.tdr; }
  dt() { return this.copy.dt(); }
  frame() { return this.copy.frame(); } // at a (re)start, where the copy and the walk agree
  body_weight() { return this.copy.body_weight(); }
  params() { return this.copy.params(); }
  params_toml() { return this.copy.params_toml(); }
  ground(x) { return this.copy.ground(x); }
  // the summary of the walk as the worker has it, once it has taken every command sent before
  summary(duration) {
    const id = ++LiveWalker.asks;
    return new Promise((resolve, reject) => { LiveWalker.waiting.set(id, { resolve, reject }); toWorker({ op: 'summary', id, duration }); });
  }
  set_param(name, value) { this.copy.set_param(name, value); toWorker({ op: 'set_param', name, value }); }
  // from the walk's time when the worker takes it; it answers with that time ('pushed')
  push(fx, fy, duration) { this.copy.push(fx, fy, duration); toWorker({ op: 'push', fx, fy, duration }); }
  add_terrain(file, text) { this.copy.add_terrain(file, text); toWorker({ op: 'add_terrain', file, text }); }
  // a preset `ahead` metres before the hip as the worker has it (at "fastest" the page's last
  // report can be metres behind); the worker answers with the TOML it placed ('terrain')
  // (the presets are fixed values of the page, so there is nothing to check here first)
  add_terrain_ahead(kind, ahead) { toWorker({ op: 'add_terrain_ahead', kind, ahead }); }
  set_scenario(file, text) {
    this.copy.set_scenario(file, text);
    this.restarted({ op: 'set_scenario', file, text });
    this.groundEpoch = this.epoch;
  }
  reset() { this.copy.reset(); this.restarted({ op: 'reset' }); }
  free() { this.copy.free(); }
}
LiveWalker.epoch = 0;
LiveWalker.asks = 0;
LiveWalker.waiting = new Map();

function fromWorker(e) {
  const m = e.data;
  if (m.op === 'summary') {
    const ask = LiveWalker.waiting.get(m.id);
    LiveWalker.waiting.delete(m.id);
    if (m.error === null) ask.resolve(m.json); else ask.reject(new Error(m.error));
  } else if (m.op === 'error') {
    note(m.message);
  } else if (m.op === 'terrain' && state.walker && m.epoch >= state.walker.groundEpoch) {
    // placed on the ground the walk has now: a reset since keeps it, so its answer still counts
    state.walker.copy.add_terrain(m.file, m.text); // the ground the page draws
    state.lastTerrain = { file: m.file, text: m.text, hip_x: state.frame[IX.hip_x] };
  } else if (m.op === 'failed') {
    // the worker is gone: no answer will come
    for (const ask of LiveWalker.waiting.values()) ask.reject(new Error(m.message));
    LiveWalker.waiting.clear();
  } else if (m.op === 'frames' && state.walker && state.walker.take(m)) {
    for (const f of m.frames) record(f);
    state.frame = m.frames[m.frames.length - 1];
  }
}

// spec: { controller, set } for a shipped set, or { controller, file, text } for a params TOML
function newWalker(spec) {
  let w;
  try {
    // ?energy=1: the metabolic model on, as `reflexgait simulate` runs (the summary then has it)
    w = new LiveWalker({ ...spec, energy: url.get('energy') === '1' });
  } catch (e) {
    note(String(e.message || e));
    return false;
  }
  if (state.walker) state.walker.free();
  state.walker = w;
  state.dropped = '';
  // the scenario picked goes on with the new walk (a set compared on the same slope)
  const sc = $('scenario').value;
  if (sc) {
    try {
      w.set_scenario(`scenarios/${sc}.toml`, CAT.scenarios[sc]);
    } catch (e) {
      $('scenario').value = '';
      state.dropped = `scenario ${sc} left: ${e.message || e}`;
    }
  }
  note(state.dropped);
  state.bodyWeight = w.body_weight();
  state.base = Object.fromEntries(JSON.parse(w.params()).map(p => [p.name, p.value]));
  buildSliders();
  restartView();
  return true;
}

// the plots and readout from the start of the walk
function restartView() {
  state.cycles.reset();
  state.series = [];
  state.frame = state.walker.frame();
  record(state.frame);
}

function restart() {
  state.walker.reset();
  note('');
  restartView();
}

function buildSliders() {
  const box = $('sliders');
  box.textContent = '';
  const ps = JSON.parse(state.walker.params()).filter(p => p.free);
  const groups = {};
  for (const p of ps) (groups[p.group] ||= []).push(p);
  for (const [g, list] of Object.entries(groups)) {
    const fs = document.createElement('fieldset');
    const lg = document.createElement('legend');
    lg.textContent = g;
    fs.appendChild(lg);
    for (const p of list) {
      const row = document.createElement('div');
      row.className = 'slider';
      const name = document.createElement('label');
      name.textContent = p.name;
      name.title = p.source;
      const r = document.createElement('input');
      r.type = 'range'; r.min = p.min; r.max = p.max; r.step = (p.max - p.min) / 1000; r.value = p.value;
      r.id = `param-${p.name}`; r.dataset.param = p.name;
      name.htmlFor = r.id;
      // the value itself, to read and to type: the slider moves on a grid of a thousandth of the
      // range, so a round value (k_p = 2.5) is typed here and used as typed. The box shows six
      // significant figures, which tell every grid point apart; its tooltip has the whole value
      // the walk and the exported TOML use (an optimized set's have 17)
      const val = document.createElement('input');
      // step: the spinner and the arrow keys move by the slider's step; `any` would be 1
      val.type = 'number'; val.step = r.step; val.min = p.min; val.max = p.max;
      val.id = `value-${p.name}`;
      const show = v => { val.value = String(+(+v).toPrecision(6)); val.title = `${p.name} = ${+v} (bounds ${p.min} to ${p.max})`; };
      show(p.value);
      const use = (v, shown) => {
        const base = state.base[p.name];
        try {
          state.walker.set_param(p.name, v);
          note('');
          if (shown === null) show(v); else { val.value = shown; val.title = `${p.name} = ${v} (bounds ${p.min} to ${p.max})`; }
          val.className = v !== base ? 'changed' : '';
          return true;
        } catch (e) {
          note(String(e.message || e));
          return false;
        }
      };
      r.addEventListener('input', () => {
        // the set's own value lies between two grid points: within half a step is the set's value;
        // and the grid's ends are the bounds themselves (min + 1000 steps can miss max by an ulp)
        const near = (a, b) => Math.abs(a - b) < r.step / 2;
        const x = parseFloat(r.value), base = state.base[p.name];
        use(near(x, base) ? base : near(x, p.max) ? p.max : near(x, p.min) ? p.min : x, null);
      });
      val.addEventListener('change', () => {
        const v = Number(val.value), now = JSON.parse(state.walker.params()).find(q => q.name === p.name).value;
        if (val.validity.badInput || val.value.trim() === '' || !Number.isFinite(v)) {
          note(`${p.name}: ${val.validity.badInput ? 'not a number' : 'no value'} (allowed: ${p.min} to ${p.max})`);
          show(now);  // the box shows the value the walk goes on with
          return;
        }
        if (use(v, val.value)) r.value = v;
        else show(now);
      });
      row.append(name, r, val);
      fs.appendChild(row);
    }
    box.appendChild(fs);
  }
}

function fillSets() {
  const c = $('controller').value;
  const info = CAT.controllers[c];
  $('set').textContent = '';
  for (const s of info.sets) $('set').add(new Option(s, s, false, s === info.default));
}

function setupLive() {
  worker = new Worker(new URL('./worker.js', import.meta.url), { type: 'module' });
  worker.onmessage = fromWorker;
  worker.onerror = e => {
    note(`worker: ${e.message}`);
    fromWorker({ data: { op: 'failed', message: `worker: ${e.message}` } });
  };
  toWorker({ op: 'play', on: state.playing });
  toWorker({ op: 'speed', speed: state.speed });
  toWorker({ op: 'until', until: state.until });
  for (const c of Object.keys(CAT.controllers)) $('controller').add(new Option(c, c));
  const asked = url.get('controller');
  $('controller').value = asked && asked in CAT.controllers ? asked : 'gh2010';
  fillSets();
  const set = url.get('set');
  if (set && CAT.controllers[$('controller').value].sets.includes(set)) $('set').value = set;
  const wrong = [asked && !(asked in CAT.controllers) ? `controller=${asked}` : '', set && $('set').value !== set ? `set=${set}` : ''].filter(Boolean);
  for (const s of Object.keys(CAT.scenarios)) $('scenario').add(new Option(s, s));
  const named = () => ({ controller: $('controller').value, set: $('set').value });
  $('controller').addEventListener('change', () => { fillSets(); newWalker(named()); });
  $('set').addEventListener('change', () => {
    if ($('set').value.startsWith('file:')) return; // the file walking now
    for (const o of [...$('set').options]) if (o.value.startsWith('file:')) o.remove();
    newWalker(named());
  });
  // back to the set's own values (a reset keeps slider edits), on the same ground, from the start
  $('revert').addEventListener('click', () => {
    for (const p of JSON.parse(state.walker.params())) {
      if (p.value !== state.base[p.name]) state.walker.set_param(p.name, state.base[p.name]);
    }
    buildSliders();
    restart();
    note("the set's own values, from the start");
  });
  $('push').addEventListener('click', () => {
    if (ended()) { note(`push: ${ended()}`); return; }
    const f = Number($('push-force').value), d = Number($('push-time').value);
    if ($('push-force').value.trim() === '' || !Number.isFinite(f) || Math.abs(f) > 1e4) { note('push: the force must be a number of newtons, from -10000 to 10000'); return; }
    if ($('push-time').value.trim() === '' || !Number.isFinite(d)) { note('push: the duration must be a number of seconds, above 0 and at most 100'); return; }
    try {
      state.walker.push(f, 0, d);
    } catch (e) {
      note(String(e.message || e));
      return;
    }
    note('');
  });
  // a pick with the pointer adds its feature at once; the keyboard's arrows and letters only move
  // through the presets (each would add one), and Enter adds the one shown
  let terrainKeys = false;
  $('terrain').addEventListener('keydown', e => {
    if (e.key === 'Enter' && terrainKeys) { terrainKeys = false; addTerrain(); }
    else if (/^(Arrow|Page|Home$|End$)/.test(e.key) || (e.key.length === 1 && e.key !== ' ')) terrainKeys = true;
  });
  $('terrain').addEventListener('pointerdown', () => { terrainKeys = false; });
  $('terrain').addEventListener('blur', () => { terrainKeys = false; $('terrain').value = ''; });
  $('terrain').addEventListener('change', () => { if (!terrainKeys) addTerrain(); });
  function addTerrain() {
    const k = $('terrain').value;
    $('terrain').value = '';
    try {
      if (k === 'flat') {
        state.walker.set_scenario('<terrain>', '');
        $('scenario').value = '';
        restartView();
      } else if (k && ended()) {
        note(`terrain: ${ended()}`);
      } else if (k) {
        // the feature starts 1.5 m ahead of the hip; the walk goes on
        state.walker.add_terrain_ahead(k, 1.5);
      }
    } catch (e) {
      note(String(e.message || e));
    }
  }
  $('scenario').addEventListener('change', () => {
    const s = $('scenario').value;
    try {
      state.walker.set_scenario(`scenarios/${s}.toml`, s ? CAT.scenarios[s] : '');
      restartView();
    } catch (e) {
      note(String(e.message || e));
    }
  });
  $('export').addEventListener('click', () => {
    const blob = new Blob([state.walker.params_toml()], { type: 'application/toml' });
    const a = document.createElement('a');
    a.href = URL.createObjectURL(blob);
    // "-edited" only where a value differs from the set's, and once (a loaded export keeps its name)
    const edited = JSON.parse(state.walker.params()).some(p => p.value !== state.base[p.name]);
    const stem = $('set').value.replace(/^file:/, '').replace(/\.toml$/, '').replace(/-edited$/, '');
    a.download = `${$('controller').value}-${stem}${edited ? '-edited' : ''}.toml`;
    a.click();
    URL.revokeObjectURL(a.href);
  });
  $('load').addEventListener('change', async () => {
    const file = $('load').files[0];
    if (!file) return;
    const text = await file.text();
    $('load').value = '';
    // a file for the other shipped controller switches to it (its `controller` key says which)
    // (a TOML basic or literal string, as the core reads it)
    const key = /^\s*controller\s*=\s*(?:"([^"]+)"|'([^']+)')/m.exec(text);
    const named = key?.[1] ?? key?.[2];
    const was = { controller: $('controller').value, set: $('set').value };
    const ctrl = named && named in CAT.controllers ? named : was.controller;
    if (ctrl !== was.controller) { $('controller').value = ctrl; fillSets(); }
    if (newWalker({ controller: ctrl, file: file.name, text })) {
      // the set picker names the file now walking; picking a set again leaves it
      for (const o of [...$('set').options]) if (o.value.startsWith('file:')) o.remove();
      $('set').add(new Option(`file: ${file.name}`, `file:${file.name}`, false, true));
      // a file of changes without a base: the CLI's note, which says where the other values come from
      const more = Walker.params_note(ctrl, file.name, text);
      note([ctrl !== was.controller ? `loaded ${file.name} (controller ${ctrl})` : `loaded ${file.name}`, more && `note: ${more}`, state.dropped].filter(Boolean).join('; '));
    } else if (ctrl !== was.controller) {
      // refused: the selection shows the walk that goes on (a file of its own included)
      $('controller').value = was.controller; fillSets();
      if (was.set.startsWith('file:')) $('set').add(new Option(`file: ${was.set.slice(5)}`, was.set, false, true));
      $('set').value = was.set;
    }
  });
  newWalker(named());
  if (wrong.length) note(`unknown ${wrong.join(', ')} in the address; showing ${$('controller').value} ${$('set').value}`);
}

// ---------------------------------------------------------------- replay mode

function parseCsv(text) {
  const lines = text.trim().split('\n');
  const head = lines[0].split(',');
  const cols = head.map(() => new Float64Array(lines.length - 1));
  for (let i = 1; i < lines.length; i++) {
    const cells = lines[i].split(',');
    for (let j = 0; j < head.length; j++) cols[j][i - 1] = +cells[j];
  }
  return Object.fromEntries(head.map((h, j) => [h, cols[j]]));
}

async function setupReplay() {
  for (const id of ['live-only-1', 'live-only-2', 'live-only-3', 'live-only-4']) $(id).style.display = 'none';
  $('mode').textContent = `replay of ${viewer.run}` + (viewer.controller ? ` (${viewer.controller}, ${viewer.params || 'its default set'})` : '');
  const r = await fetch('run/trajectory.csv');
  if (!r.ok) throw new Error(`run/trajectory.csv: ${r.status}`);
  const tr = parseCsv(await r.text());
  // the run's body draws the poses, from its resolved configuration (a controller or model of
  // the user's files included); so does its ground
  const c = await fetch('run/config.resolved.toml');
  if (!c.ok) throw new Error(`run/config.resolved.toml: ${c.status}`);
  state.walker = Walker.from_resolved(await c.text());
  state.bodyWeight = state.walker.body_weight();
  const pts = viewer.terrain || [];
  state.ground = x => {
    if (!pts.length) return 0;
    if (x <= pts[0][0]) return pts[0][1];
    if (x >= pts[pts.length - 1][0]) return pts[pts.length - 1][1];
    // the first point at or past x, by bisection: the scene asks for the ground every 5 mm
    let lo = 1, hi = pts.length - 1;
    while (lo < hi) {
      const mid = (lo + hi) >> 1;
      if (pts[mid][0] < x) lo = mid + 1; else hi = mid;
    }
    const [x0, y0] = pts[lo - 1], [x1, y1] = pts[lo];
    return y0 + (y1 - y0) * (x - x0) / (x1 - x0);
  };
  const q = ['x_hip', 'y_hip', 'psi_hat', 'psi_thigh_l', 'psi_shank_l', 'psi_foot_l', 'psi_thigh_r', 'psi_shank_r', 'psi_foot_r'];
  const n = tr.time.length;
  state.replay = { tr, n, i: 0, t: tr.time[0] };
  state.replayFrame = i => {
    const f = new Float64Array(NAMES.length);
    const pose = state.walker.pose_points(Float64Array.from(q.map(k => tr[`q_${k}`][i])));
    f[IX.time] = tr.time[i];
    f[IX.x_com] = tr.x_com[i];
    // the trunk's speed, as the live walk gives it: the recording has its x, not its rate
    f[IX.v_com] = i > 0 ? (tr.x_com[i] - tr.x_com[i - 1]) / (tr.time[i] - tr.time[i - 1]) : tr.qd_x_hip[0];
    pose.forEach((v, k) => { f[IX.hip_x + k] = v; });
    for (const s of ['l', 'r']) {
      for (const m of ['sol', 'ta', 'gas', 'vas', 'ham', 'glu', 'hfl']) f[IX[`act_${m}_${s}`]] = tr[`act_${m}_${s}`][i];
      f[IX[`grf_x_${s}`]] = tr[`grf_x_${s}`][i];
      f[IX[`grf_y_${s}`]] = tr[`grf_y_${s}`][i];
      // the trajectory has no centre of pressure: the arrow starts mid-foot
      f[IX[`cop_x_${s}`]] = 0.5 * (f[IX[`heel_${s}_x`]] + f[IX[`ball_${s}_x`]]);
      f[IX[`stance_${s}`]] = tr[`stance_${s}`][i];
      for (const j of ['ankle', 'knee', 'hip']) f[IX[`phi_${j}_${s}`]] = tr[`phi_${j}_${s}`][i];
    }
    f[IX.theta_trunk] = tr.theta_trunk[i];
    f[IX.running] = 1;
    f[IX.push_x] = state.walker.push_at(tr.time[i]);
    return f;
  };
  state.frame = state.replayFrame(0);
  record(state.frame);
}

// ---------------------------------------------------------------- loop

const scene = new Scene($('scene'));
const ground = x => (state.replay ? state.ground(x) : state.walker.ground(x));

function stepReplay(wall) {
  const rp = state.replay, tr = rp.tr;
  if (state.speed === 'max') rp.t += wall * 50; else rp.t += wall * state.speed;
  let i = rp.i;
  while (i + 1 < rp.n && tr.time[i + 1] <= rp.t) {
    i++;
    if (i % 2 === 0) record(state.replayFrame(i));
  }
  if (i + 1 >= rp.n) setPlaying(false);
  rp.i = i;
  state.frame = state.replayFrame(i);
}

// steps per minute over the last six steps (a replay: over the last right-leg cycle); null before.
// A touchdown within STEP_MIN of the one before it (either leg) is a bounce of the same landing,
// not a step: a bouncing start (appendix_d's opt-1.0) read 849 steps/min
const STEP_MIN = 0.2;
function cadence() {
  if (!state.replay) {
    const all = state.walker.touchdowns(), td = [];
    for (let i = all.length - 1; i >= 0 && td.length < 7; i--) {
      if (!td.length || td[td.length - 1] - all[i] >= STEP_MIN) td.push(all[i]);
    }
    const k = td.length;
    return k >= 3 ? 60 * (k - 1) / (td[0] - td[k - 1]) : null;
  }
  const c = state.cycles.last;
  return c ? 120 / (c[c.length - 1].t - c[0].t) : null;
}

// why a live walk takes no more commands, or false while it walks
function ended() {
  return state.walker.status() !== 'running' && `the walk has ended (${ENDED[state.walker.status()] || state.walker.status()}); reset first`;
}

// the speed is measured at "fastest" and at set speeds from 10x (where a machine may not keep up)
const metered = () => state.speed === 'max' || state.speed >= 10;

// a walk's end in words (the core's status identifiers are for files and scripts)
const ENDED = {
  hip_below_threshold: 'fell: hip too low', trunk_pitch_limit: 'fell: trunk pitched over',
  airborne: 'thrown: no foot on the ground for 1 s', diverged: 'diverged', interrupted: 'stopped',
};

function setPlaying(on) {
  state.playing = on;
  $('play').textContent = on ? 'pause' : 'play';
}

// a live walk stopped at the address's until (play walks on past it)
function atUntil() {
  return !state.replay && state.until !== null && state.walker.status() === 'running' && state.walker.time() >= state.until - 0.5 * state.walker.dt();
}

// what the header's badge says, and whether the walk ended without walking on
function statusOf() {
  if (state.replay) {
    const rp = state.replay, o = viewer.outcome;
    if (rp.i + 1 < rp.n) return [state.playing ? 'replay' : 'replay paused', false];
    // an interrupted run stopped; it did not fall
    const fell = o && !o.walked && o.fall_reason !== 'interrupted';
    const how = o ? (o.walked ? `: walked ${o.sim_time.toFixed(1)} s` : `: ${ENDED[o.fall_reason] || o.fall_reason} at ${o.sim_time.toFixed(2)} s`) : '';
    return [`replay ended${how}`, !!fell];
  }
  const st = state.walker.status();
  // the worker stops within half a step of until, as it rounds it to the step
  if (atUntil()) return [`stopped at until=${state.until} s (play walks on)`, false];
  if (st === 'running') return [state.playing ? 'walking' : 'paused', false];
  return [ENDED[st] || st, true];
}

// the speed reached at "fastest", and at a set speed the machine cannot keep up with
function rate() {
  if (!state.rtf) return '';
  if (state.speed === 'max') return `${state.rtf.toFixed(0)}x real time`;
  return state.rtf < 0.9 * state.speed ? `${state.rtf.toFixed(0)}x real time (behind the ${state.speed}x asked)` : '';
}

function readout() {
  const f = state.frame, t = f[IX.time];
  const s = state.series;
  const mean = s.length ? s[s.length - 1].mean : null;
  const c = s.length ? s[s.length - 1].cad : null;
  const cad = c === null ? '- steps/min' : `${c.toFixed(1)} steps/min`;
  const travelled = f[IX.x_com] - (state.x0 ?? f[IX.x_com]);
  $('readout').textContent = `t ${t.toFixed(2)} s   speed ${mean === null ? '-' : mean.toFixed(2) + ' m/s'}   ${cad}   ` +
    `distance ${travelled.toFixed(2)} m   ${rate()}`;
  const [text, ended] = statusOf();
  $('status').textContent = text;
  $('status').className = 'status' + (ended ? ' fell' : '');
  // a walk that ended steps no more: the button says so, and says pause again once a reset or
  // another set walks on (playing is kept, so that they do)
  const label = state.playing && !(ended && !state.replay) && !atUntil() ? 'pause' : 'play';
  if ($('play').textContent !== label) $('play').textContent = label;
}

function drawPlots() {
  const b = human.available ? human.bands : {};
  const { last, current } = state.cycles;
  cyclePlot($('plot-hip'), 'hip flexion (right)', 'hip_flexion', 'deg', b.hip_flexion, last, current, [-30, 50]);
  cyclePlot($('plot-knee'), 'knee flexion (right)', 'knee_flexion', 'deg', b.knee_flexion, last, current, [-10, 80]);
  cyclePlot($('plot-ankle'), 'ankle dorsiflexion (right)', 'ankle_dorsiflexion', 'deg', b.ankle_dorsiflexion, last, current, [-35, 30]);
  cyclePlot($('plot-grf'), 'vertical GRF (right)', 'grf', 'BW', b.grf_vertical, last, current, [0, 2]);
  seriesPlot($('plot-speed'), 'speed of the trunk', 'm/s, last 20 s', state.series,
    [['v', 'rgba(40,90,160,0.35)', 1], ['mean', '#285aa0', 2]], [0, 2.5]);
  seriesPlot($('plot-cadence'), 'cadence', 'steps/min, last 20 s', state.series, [['cad', '#285aa0', 2]], [60, 140]);
}

function tick(now) {
  const wall = state.lastTick === null ? 0 : Math.min((now - state.lastTick) / 1000, 0.1);
  if (state.lastTick !== null) state.intervals.push(now - state.lastTick);
  if (state.intervals.length > 600) state.intervals.shift();
  state.lastTick = now;
  // a live walk steps in the worker; a replay here
  if (state.playing && state.replay) stepReplay(wall);
  state.rtf = !state.replay && metered() && state.ffWall ? state.ffSim / state.ffWall : null;
  // the push the walk felt, a scenario's as the button's (a replay's from its scenario)
  scene.draw(state.frame, IX, ground, { bodyWeight: state.bodyWeight, push: state.frame[IX.push_x] });
  drawPlots();
  readout();
  if (state.firstFrameMs === null) state.firstFrameMs = performance.now();
  requestAnimationFrame(tick);
}

// fast-forward speed over whole frames (stepping, drawing and the browser's own work)
let ffLast = null;
function ffMeter(now) {
  const going = state.until === null || state.walker.time() < state.until - 1e-9;
  if (ffLast && state.walker.time() < ffLast.t) {
    // a reset or another set walks from t = 0: a new measurement, not a step back in time
    ffLast = null;
    state.ffSim = state.ffWall = 0;
  }
  if (metered() && state.playing && !state.replay && state.walker.status() === 'running' && going) {
    if (ffLast) {
      state.ffSim = 0.9 * (state.ffSim || 0) + 0.1 * (state.walker.time() - ffLast.t);
      state.ffWall = 0.9 * (state.ffWall || 0) + 0.1 * (now - ffLast.now) / 1000;
    }
    ffLast = { t: state.walker.time(), now };
  } else {
    ffLast = null;
    state.ffSim = state.ffWall = 0;
  }
  requestAnimationFrame(ffMeter);
}

$('play').addEventListener('click', () => {
  // an ended walk reads "play", and plays again from its start: a replay, and a live walk (a
  // reset that walks)
  if (state.replay && !state.playing && state.replay.i + 1 >= state.replay.n) $('reset').click();
  else if (!state.replay && state.walker && ended()) {
    setPlaying(true);
    restart();
  } else if (state.walker && atUntil()) {
    state.until = null;
    setPlaying(true);
  } else setPlaying(!state.playing);
});
$('reset').addEventListener('click', () => {
  if (state.replay) { state.replay.i = 0; state.replay.t = state.replay.tr.time[0]; state.cycles.reset(); state.series = []; setPlaying(true); }
  else restart();
});
$('speed').addEventListener('change', () => {
  const v = $('speed').value;
  state.speed = v === 'max' ? 'max' : parseFloat(v);
});
// the address's speed and until, checked as the controls would be: a bad one is said, not run
const addressNotes = [];
if (url.get('speed')) {
  const v = url.get('speed'), x = Number(v);
  if (v === 'max' || (Number.isFinite(x) && x >= 0.1 && x <= 50)) {
    if (v !== 'max' && ![...$('speed').options].some(o => o.value === v)) $('speed').add(new Option(`${x}x`, v));
    $('speed').value = v;
    state.speed = v === 'max' ? 'max' : x;
  } else {
    addressNotes.push(`speed=${v} in the address is not 0.1 to 50 or max; walking at 1x`);
  }
}
if (url.get('until')) {
  const x = Number(url.get('until'));
  if (Number.isFinite(x) && x > 0) state.until = x;
  else addressNotes.push(`until=${url.get('until')} in the address is not a time > 0 s; walking on`);
}

try {
  if (viewer.mode === 'replay') await setupReplay(); else setupLive();
  if (!human.available) lasting = `human reference bands not shown: ${human.reason || 'no humandata.json'}`;
  if (addressNotes.length || lasting) note([$('note').textContent, ...addressNotes].filter(Boolean).join('; '));
} catch (e) {
  note(String(e.message || e));
}

// what a test (or a curious user at the console) can read
window.reflexgait = {
  state, IX, NAMES, Walker, scene,
  catalog: CAT,
  ready: true,
  summary: d => state.walker.summary(d),
  fps: () => {
    const a = [...state.intervals].sort((x, y) => x - y);
    return { median_ms: a[Math.floor(a.length / 2)], p95_ms: a[Math.floor(a.length * 0.95)], n: a.length };
  },
};
requestAnimationFrame(tick);
requestAnimationFrame(ffMeter);
