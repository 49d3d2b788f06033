// Live plots: joint angles and vertical GRF of the right leg over its last gait cycle against
// the human mean +- SD, and speed and cadence over time. Drawn on canvas by hand: a charting
// library (uPlot, Chart.js) would have to ship inside the package, since the page works offline
// and has no build step, and each plot here is a band and two polylines.

// One gait cycle of the right leg, from touchdown to the next: the walk's own touchdowns (addAt), or
// a recorded run's vertical GRF rising from zero (add).
export class CycleRecorder {
  constructor() { this.reset(); }
  reset() { this.current = []; this.last = null; this.cycles = 0; this.wasOn = null; this.started = false; this.lastTd = -Infinity; this.cycleStart = -Infinity; this.pending = []; }
  // sample: {t, ankle_dorsiflexion, knee_flexion, hip_flexion, grf}; on: the right foot is loaded
  add(sample, on) {
    if (this.wasOn === false && on) {
      if (!this.started) {
        this.started = true;
      } else if (sample.t - this.current[0].t > 0.6) {
        // a heel that bounces starts no cycle: human strides last more than 0.6 s
        this.last = this.current;
        this.cycles += 1;
        this.current = [];
      }
    }
    this.wasOn = on;
    if (this.started) this.current.push(sample);
  }
  // the same from the walk's own touchdown times (td, ascending; the latest few): a cycle begins
  // at the first sample at or after each, so it does not depend on how far apart the samples are.
  // A touchdown is known only once its debounce has passed, samples after it: they move to the
  // cycle it begins (before the first, they wait in `pending`, which is not drawn).
  addAt(sample, td) {
    let k = td.length - 1;
    while (k >= 0 && td[k] > sample.t) k--;
    if (k >= 0 && td[k] > this.lastTd && this.started && td[k] - this.cycleStart <= 0.6) {
      // a heel that bounces starts no cycle, as in add (a bouncing start drew a 66 ms "cycle")
      this.lastTd = td[k];
    } else if (k >= 0 && td[k] > this.lastTd) {
      const t0 = td[k], buf = this.started ? this.current : this.pending;
      this.lastTd = t0;
      this.cycleStart = t0;
      const keep = buf.filter(s => s.t < t0);
      if (this.started && keep.length) {
        this.last = keep;
        this.cycles += 1;
      }
      this.started = true;
      this.current = buf.filter(s => s.t >= t0);
      this.pending = [];
    }
    if (this.started) this.current.push(sample);
    else if (this.pending.push(sample) > 1000) this.pending.shift();
  }
}

function frameOf(ctx, title, unit) {
  const c = ctx.canvas;
  ctx.clearRect(0, 0, c.width, c.height);
  ctx.fillStyle = '#333';
  ctx.font = '12px system-ui';
  ctx.fillText(title, 6, 14);
  ctx.fillStyle = '#888';
  ctx.font = '10px system-ui';
  ctx.fillText(unit, c.width - 6 - ctx.measureText(unit).width, 14);
}

// A cycle plot: band = {mean:[101], sd:[101]} or null; last, current: arrays of {pct-able samples}.
export function cyclePlot(canvas, title, key, unit, band, last, current, range) {
  const ctx = canvas.getContext('2d');
  frameOf(ctx, title, unit);
  const c = canvas, L = 30, R = 6, T = 20, B = 18;
  const w = c.width - L - R, h = c.height - T - B;
  const [lo, hi] = range;
  const X = p => L + w * p / 100, Y = v => T + h * (1 - (v - lo) / (hi - lo));
  ctx.strokeStyle = '#eee'; ctx.lineWidth = 1;
  ctx.fillStyle = '#999'; ctx.font = '10px system-ui';
  const step = niceStep(hi - lo);
  for (let v = Math.ceil(lo / step) * step; v <= hi; v += step) {
    ctx.beginPath(); ctx.moveTo(L, Y(v)); ctx.lineTo(L + w, Y(v)); ctx.stroke();
    ctx.fillText(String(+v.toFixed(2)), 2, Y(v) + 3);
  }
  // the end labels inside the canvas: 0 % from the axis, 100 % up to the edge
  for (const [p, align] of [[0, 'left'], [50, 'center'], [100, 'right']]) {
    ctx.textAlign = align;
    ctx.fillText(`${p}%`, X(p), c.height - 4);
  }
  ctx.textAlign = 'left';
  // curves beyond the range (an impact's force, a fall's angles) stop at the plot's edge
  ctx.save();
  ctx.beginPath(); ctx.rect(L, T, w, h); ctx.clip();
  if (band) {
    ctx.beginPath();
    for (let i = 0; i <= 100; i++) ctx.lineTo(X(i), Y(band.mean[i] + band.sd[i]));
    for (let i = 100; i >= 0; i--) ctx.lineTo(X(i), Y(band.mean[i] - band.sd[i]));
    ctx.closePath(); ctx.fillStyle = 'rgba(120,140,160,0.25)'; ctx.fill();
    ctx.beginPath();
    for (let i = 0; i <= 100; i++) ctx.lineTo(X(i), Y(band.mean[i]));
    ctx.strokeStyle = '#789'; ctx.setLineDash([4, 3]); ctx.lineWidth = 1; ctx.stroke(); ctx.setLineDash([]);
  }
  const curve = (cyc, color, width, dur) => {
    if (!cyc || cyc.length < 2) return;
    const t0 = cyc[0].t, T1 = dur || (cyc[cyc.length - 1].t - t0);
    ctx.beginPath();
    for (const s of cyc) ctx.lineTo(X(100 * (s.t - t0) / T1), Y(s[key]));
    ctx.strokeStyle = color; ctx.lineWidth = width; ctx.stroke();
  };
  const dur = last && last.length > 1 ? last[last.length - 1].t - last[0].t : null;
  curve(current, 'rgba(200,80,40,0.35)', 1.5, dur);
  curve(last, '#c84f28', 2, null);
  ctx.restore();
}

function niceStep(span) {
  const raw = span / 4, p = Math.pow(10, Math.floor(Math.log10(raw)));
  for (const m of [1, 2, 2.5, 5, 10]) if (m * p >= raw) return m * p;
  return 10 * p;
}

// a series over the last `window` s: lines = [[key, color, width]], range [lo, hi]
export function seriesPlot(canvas, title, unit, series, lines, range, window = 20) {
  const ctx = canvas.getContext('2d');
  frameOf(ctx, title, unit);
  if (series.length < 2) return;
  const c = canvas, L = 30, R = 6, T = 20, B = 14;
  const w = c.width - L - R, h = c.height - T - B;
  const tEnd = series[series.length - 1].t, t0 = tEnd - window;
  const [lo, hi] = range;
  const X = t => L + w * (t - t0) / window, Y = v => T + h * (1 - (v - lo) / (hi - lo));
  ctx.fillStyle = '#999'; ctx.font = '10px system-ui'; ctx.strokeStyle = '#eee';
  const step = niceStep(hi - lo);
  for (let v = Math.ceil(lo / step) * step; v <= hi; v += step) {
    ctx.beginPath(); ctx.moveTo(L, Y(v)); ctx.lineTo(L + w, Y(v)); ctx.stroke();
    ctx.fillText(String(+v.toFixed(2)), 2, Y(v) + 3);
  }
  for (const [key, color, width] of lines) {
    ctx.beginPath();
    let on = false;
    for (const s of series) {
      if (s.t < t0 || s[key] === null || s[key] === undefined) { on = false; continue; }
      const y = Y(Math.max(lo, Math.min(hi, s[key])));
      if (on) ctx.lineTo(X(s.t), y); else ctx.moveTo(X(s.t), y);
      on = true;
    }
    ctx.strokeStyle = color; ctx.lineWidth = width; ctx.stroke();
  }
}
