// The scene: ground, walker and ground forces, from one frame laid out as frame_names().

const MUSCLES = ['sol', 'ta', 'gas', 'vas', 'ham', 'glu', 'hfl'];

// activation 0..1 -> pale blue .. red
function actColor(a) {
  const x = Math.max(0, Math.min(1, a));
  const r = Math.round(90 + 165 * x), g = Math.round(150 - 110 * x), b = Math.round(200 - 170 * x);
  return `rgb(${r},${g},${b})`;
}

function P(f, ix, name) {
  return [f[ix[name + '_x']], f[ix[name + '_y']]];
}

function add(a, b, s = 1) { return [a[0] + s * b[0], a[1] + s * b[1]]; }
function sub(a, b) { return [a[0] - b[0], a[1] - b[1]]; }
function unit(v) { const n = Math.hypot(v[0], v[1]) || 1; return [v[0] / n, v[1] / n]; }
function normal(v) { return [-v[1], v[0]]; }

// Schematic muscle paths of one leg: each from one segment, past the joint(s) it crosses on the
// side it pulls, to the next (what the lines mean is activation, not anatomy).
function musclePaths(hip, head, knee, ankle, heel, ball) {
  const ut = unit(sub(knee, hip)), us = unit(sub(ankle, knee)), uf = unit(sub(ball, heel)), uh = unit(sub(head, hip));
  const nt = normal(ut), ns = normal(us), nh = normal(uh);
  // normal() turns a down-pointing limb axis forward and the trunk's up axis backward
  return {
    sol: [add(add(ankle, us, -0.25), ns, -0.03), add(ankle, ns, -0.05), add(heel, uf, 0.02)],
    ta: [add(add(ankle, us, -0.30), ns, 0.03), add(ankle, ns, 0.04), add(ankle, uf, 0.09)],
    gas: [add(add(knee, ut, -0.06), nt, -0.03), add(add(knee, us, 0.08), ns, -0.05), add(heel, uf, 0.02)],
    vas: [add(add(hip, ut, 0.2), nt, 0.05), add(add(knee, ut, -0.04), nt, 0.06), add(add(knee, us, 0.08), ns, 0.04)],
    ham: [add(hip, nh, 0.07), add(add(hip, ut, 0.12), nt, -0.07), add(add(knee, us, 0.07), ns, -0.04)],
    glu: [add(add(hip, uh, 0.14), nh, 0.07), add(hip, nt, -0.08), add(add(hip, ut, 0.18), nt, -0.04)],
    hfl: [add(add(hip, uh, 0.14), nh, -0.07), add(hip, nt, 0.08), add(add(hip, ut, 0.18), nt, 0.04)],
  };
}

export class Scene {
  constructor(canvas) {
    this.c = canvas;
    this.ctx = canvas.getContext('2d');
    this.scale = 185;     // px per m: 2.3 m of height
    this.camX = null;
    this.camY = 0;
  }

  draw(f, ix, ground, opts = {}) {
    const { ctx, c, scale } = this;
    const hipX = f[ix.hip_x];
    // the camera follows the hip along and the ground under it up and down, smoothly, and
    // jumps on a reset; on a slope or after steps the walker stays in the picture
    const groundY = ground(hipX);
    if (this.camX === null || Math.abs(this.camX - hipX) > 3 || Math.abs(this.camY - groundY) > 1) {
      this.camX = hipX;
      this.camY = groundY;
    }
    // at fast-forward the hip moves metres between frames, and the smoothing alone would leave
    // the camera metres behind it (about 7 m at 80x, the walker at the picture's edge): the lag
    // is capped at 0.3 m, which a walk at 1x (about 8 cm behind) never reaches; a cap, not a
    // switch, so the camera does not jump where the speed crosses a threshold
    this.lastHipX = hipX;
    this.camX += 0.2 * (hipX - this.camX);
    this.camX = Math.min(Math.max(this.camX, hipX - 0.3), hipX + 0.3);
    this.camY += 0.1 * (groundY - this.camY);
    // and so up and down: on a slope at fast-forward the ground moves a metre between frames,
    // and the picture keeps 0.2 m below it (at 1x on a 5 % slope the lag is about 1 cm)
    this.camY = Math.min(Math.max(this.camY, groundY - 0.15), groundY + 0.15);
    const x0 = this.camX - 0.45 * c.width / scale;
    const y0 = this.camY - 0.2;
    const X = x => (x - x0) * scale, Y = y => c.height - (y - y0) * scale;
    const pt = p => [X(p[0]), Y(p[1])];
    ctx.clearRect(0, 0, c.width, c.height);

    // ground and 1 m marks
    const xs = x0, xe = x0 + c.width / scale;
    ctx.beginPath();
    ctx.moveTo(X(xs), c.height);
    // every 5 mm, under a pixel at this scale: a step's 1 mm face is drawn upright
    for (let x = xs; x <= xe + 0.005; x += 0.005) ctx.lineTo(X(x), Y(ground(x)));
    ctx.lineTo(X(xe + 0.005), c.height);
    ctx.closePath();
    ctx.fillStyle = '#d9d2c3';
    ctx.fill();
    ctx.strokeStyle = '#8a7f6a';
    ctx.lineWidth = 1.5;
    ctx.stroke();
    ctx.fillStyle = '#776';
    ctx.font = '11px system-ui';
    for (let m = Math.ceil(xs); m <= xe; m++) {
      ctx.fillRect(X(m) - 0.5, Y(ground(m)), 1, 8);
      ctx.fillText(`${m} m`, X(m) + 3, Y(ground(m)) + 18);
    }

    const hip = P(f, ix, 'hip'), head = P(f, ix, 'head');
    const legs = {};
    for (const s of ['l', 'r']) {
      legs[s] = { knee: P(f, ix, `knee_${s}`), ankle: P(f, ix, `ankle_${s}`), heel: P(f, ix, `heel_${s}`), ball: P(f, ix, `ball_${s}`) };
    }
    const seg = (a, b, w, color) => {
      ctx.beginPath();
      ctx.moveTo(...pt(a));
      ctx.lineTo(...pt(b));
      ctx.lineWidth = w * scale;
      ctx.lineCap = 'round';
      ctx.strokeStyle = color;
      ctx.stroke();
    };
    const drawLeg = (s, far) => {
      const L = legs[s];
      const bone = far ? '#9aa3ab' : '#4b5863';
      seg(hip, L.knee, 0.075, bone);
      seg(L.knee, L.ankle, 0.06, bone);
      ctx.beginPath();
      ctx.moveTo(...pt(L.ankle)); ctx.lineTo(...pt(L.heel)); ctx.lineTo(...pt(L.ball)); ctx.closePath();
      ctx.fillStyle = bone; ctx.strokeStyle = bone; ctx.lineWidth = 0.02 * scale; ctx.lineJoin = 'round';
      ctx.fill(); ctx.stroke();
      const paths = musclePaths(hip, head, L.knee, L.ankle, L.heel, L.ball);
      MUSCLES.forEach(m => {
        const a = f[ix[`act_${m}_${s}`]];
        ctx.beginPath();
        const p = paths[m];
        ctx.moveTo(...pt(p[0]));
        for (let k = 1; k < p.length; k++) ctx.lineTo(...pt(p[k]));
        ctx.lineWidth = (0.012 + 0.018 * a) * scale;
        ctx.strokeStyle = actColor(a);
        ctx.globalAlpha = far ? 0.45 : 0.95;
        ctx.stroke();
        ctx.globalAlpha = 1;
      });
    };
    drawLeg('l', true);
    // the HAT's top end is the top of the head: the head lies inside it
    const hd = add(head, unit(sub(head, hip)), -0.1);
    seg(hip, hd, 0.16, '#6d7c88');
    ctx.beginPath();
    ctx.arc(...pt(hd), 0.1 * scale, 0, 2 * Math.PI);
    ctx.fillStyle = '#6d7c88';
    ctx.fill();
    drawLeg('r', false);

    // ground reaction forces: 0.25 m per body weight, from the centre of pressure
    for (const s of ['l', 'r']) {
      const fy = f[ix[`grf_y_${s}`]], fx = f[ix[`grf_x_${s}`]];
      if (fy <= 0) continue;
      const bw = opts.bodyWeight || 800;
      const cx = f[ix[`cop_x_${s}`]];
      const base = [cx, ground(cx)];
      const tip = [cx + 0.25 * fx / bw, base[1] + 0.25 * fy / bw];
      arrow(ctx, pt(base), pt(tip), s === 'r' ? '#1b7f3b' : '#7fb58f');
    }
    // below a micronewton there is no push (a vertical one leaves about 1e-14 N forward)
    if (Math.abs(opts.push || 0) > 1e-6) {
      // 0.1 m per 100 N, at least 0.1 m so a small push still shows, at most 1 m
      const dir = Math.sign(opts.push), len = Math.min(1, Math.max(0.1, 0.001 * Math.abs(opts.push)));
      const a = add(hip, unit(sub(head, hip)), 0.35);
      arrow(ctx, pt([a[0] - dir * (0.05 + len), a[1]]), pt([a[0] - dir * 0.05, a[1]]), '#d33');
    }
  }
}

function arrow(ctx, a, b, color) {
  const [dx, dy] = [b[0] - a[0], b[1] - a[1]];
  const n = Math.hypot(dx, dy);
  if (n < 2) return;
  const ux = dx / n, uy = dy / n;
  ctx.strokeStyle = color; ctx.fillStyle = color; ctx.lineWidth = 3; ctx.lineCap = 'butt';
  ctx.beginPath(); ctx.moveTo(a[0], a[1]); ctx.lineTo(b[0] - 8 * ux, b[1] - 8 * uy); ctx.stroke();
  ctx.beginPath(); ctx.moveTo(b[0], b[1]);
  ctx.lineTo(b[0] - 10 * ux - 5 * uy, b[1] - 10 * uy + 5 * ux);
  ctx.lineTo(b[0] - 10 * ux + 5 * uy, b[1] - 10 * uy - 5 * ux);
  ctx.closePath(); ctx.fill();
}
