// The grasp in 3D, drawn on a 2D canvas: contact points, inward normals (the cones'
// axes), friction cones as wireframes (elliptic when orthotropic) with four
// generators, the best contact forces as arrows scaled to the load, and the load as an
// arrow at its point. A soft finger (`torsional_friction` gamma > 0) has a dotted ring
// about its normal, the size of its patch, and its torsion drawn on it as a curved
// arrow (turning by the right hand about the normal, its sweep the share of the
// torsion the cone allows at that normal force, |tau_n| / (gamma r_n)); a
// `max_normal_force` caps its cone with a lid at the height of that force, to the
// arrows' scale; a frictionless contact (`"friction": 0`) has no cone, only its normal
// line. Perspective projection, painter's order (far first). Drag to
// orbit, wheel to zoom; with focus, the arrow keys orbit, +/- zoom, Home resets.
// A cone whose force leaves it, or a finger whose joint torque passes its limit, is
// drawn in vermillion, thicker, and labelled, so a violation is not shown by colour
// alone. No WebGL: headless browsers without a GPU draw it too.
// The camera frames everything drawn (cones, arrows, labels) in a sphere about the
// grasp's centre, so a load arrow longer than the grasp stays on the canvas.

const COLOURS = {
  background: '#ffffff',
  point: '#000000',
  cone: '#8c8c8c',
  axis: '#8c8c8c',
  violated: '#D55E00',
  force: '#0072B2',
  torsion: '#56B4E9',
  load: '#CC79A7',
  text: '#000000',
  x: '#D55E00',
  y: '#009E73',
  z: '#0072B2',
};

const sub = (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
const add = (a, b) => [a[0] + b[0], a[1] + b[1], a[2] + b[2]];
const mul = (a, s) => [a[0] * s, a[1] * s, a[2] * s];
const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
const norm = (a) => Math.sqrt(dot(a, a));
const unit = (a) => {
  const n = norm(a);
  return n > 0 ? mul(a, 1 / n) : [0, 0, 0];
};
const isVec = (v) => Array.isArray(v) && v.length === 3 && v.every((x) => typeof x === 'number' && Number.isFinite(x));

/** A contact's frame as the library builds it (README "Problem JSON"). */
export function contactFrame(contact) {
  const n = unit(contact.normal);
  let t;
  if (isVec(contact.tangent)) {
    t = sub(contact.tangent, mul(n, dot(contact.tangent, n)));
  }
  if (!t || norm(t) < 1e-12) {
    // The world axis least aligned with the normal (the first of x, y, z on a tie).
    const a = n.map(Math.abs);
    let k = 0;
    for (let i = 1; i < 3; i++) if (a[i] < a[k]) k = i;
    const e = [0, 0, 0];
    e[k] = 1;
    t = sub(e, mul(n, dot(e, n)));
  }
  const t1 = unit(t);
  const t2 = cross(n, t1);
  const f = contact.friction;
  const [mu1, mu2] = Array.isArray(f) ? [f[0], f[1]] : [f, f];
  // `"friction": 0` (the number) is a frictionless contact; an orthotropic pair keeps
  // both coefficients above 0.
  const frictionless = f === 0;
  const gamma = typeof contact.torsional_friction === 'number' && contact.torsional_friction > 0 ? contact.torsional_friction : 0;
  const limit = (v) => (typeof v === 'number' && Number.isFinite(v) ? v : null);
  return { n, t1, t2, mu1, mu2, frictionless, gamma, maxNormal: limit(contact.max_normal_force), minNormal: limit(contact.min_normal_force) };
}

/**
 * How far a contact's force leaves its friction law, in force units, as the library's
 * check measures it: the soft-finger cone |(r_t1/mu_1, r_t2/mu_2, tau_n/gamma)| <= r_n
 * (the point contact's cone when gamma is 0), and for a frictionless contact the size
 * of its tangential force itself (and any negative normal force).
 */
export function frictionExcess(frame, f) {
  const [t1, t2] = f.tangential || [0, 0];
  if (frame.frictionless) return Math.max(Math.hypot(t1, t2), -f.normal_force, 0);
  const tau = typeof f.torsion === 'number' ? f.torsion : 0;
  const twist = frame.gamma > 0 ? tau / frame.gamma : tau === 0 ? 0 : Infinity;
  return Math.max(0, Math.hypot(t1 / frame.mu1, t2 / frame.mu2, twist) - f.normal_force);
}

/**
 * Per contact: how far its force leaves its friction law (cone), its normal force
 * beyond its limits (`max_normal_force`, `min_normal_force`), and its joints' worst
 * torque excess.
 */
export function violations(problem, forces) {
  return problem.contacts.map((c, i) => {
    const f = forces && forces[i];
    if (!f) return { friction: 0, limit: 0, torque: 0 };
    const frame = contactFrame(c);
    const friction = frictionExcess(frame, f);
    let limit = 0;
    if (frame.maxNormal != null) limit = Math.max(limit, f.normal_force - frame.maxNormal);
    if (frame.minNormal != null) limit = Math.max(limit, frame.minNormal - f.normal_force);
    let torque = 0;
    const j = c.joints;
    if (j && Array.isArray(j.jacobian) && isVec(f.force)) {
      const k = j.jacobian[0].length;
      for (let col = 0; col < k; col++) {
        let tau = 0;
        for (let r = 0; r < 3; r++) tau += j.jacobian[r][col] * f.force[r];
        torque = Math.max(torque, tau - j.torque_max[col], j.torque_min[col] - tau);
      }
    }
    return { friction, limit, torque: Math.max(0, torque) };
  });
}

export class GraspView {
  constructor(canvas, describe) {
    this.canvas = canvas;
    this.describe = describe;
    this.problem = null;
    this.forces = null;
    this.yaw = -0.9;
    this.pitch = 0.45;
    this.zoom = 1;
    this.pending = false;
    this.attach();
    new ResizeObserver(() => this.request()).observe(canvas);
  }

  attach() {
    const c = this.canvas;
    let drag = null;
    c.addEventListener('pointerdown', (e) => {
      drag = { x: e.clientX, y: e.clientY };
      c.setPointerCapture(e.pointerId);
    });
    c.addEventListener('pointermove', (e) => {
      if (!drag) return;
      this.orbit((e.clientX - drag.x) * -0.01, (e.clientY - drag.y) * 0.01);
      drag = { x: e.clientX, y: e.clientY };
    });
    const end = () => {
      drag = null;
    };
    c.addEventListener('pointerup', end);
    c.addEventListener('pointercancel', end);
    c.addEventListener(
      'wheel',
      (e) => {
        e.preventDefault();
        this.setZoom(this.zoom * Math.exp(-e.deltaY * 0.001));
      },
      { passive: false },
    );
    c.addEventListener('keydown', (e) => {
      const step = e.shiftKey ? 0.3 : 0.08;
      switch (e.key) {
        case 'ArrowLeft': this.orbit(step, 0); break;
        case 'ArrowRight': this.orbit(-step, 0); break;
        case 'ArrowUp': this.orbit(0, step); break;
        case 'ArrowDown': this.orbit(0, -step); break;
        case '+': case '=': case 'PageUp': this.setZoom(this.zoom * 1.15); break;
        case '-': case '_': case 'PageDown': this.setZoom(this.zoom / 1.15); break;
        case 'Home': this.yaw = -0.9; this.pitch = 0.45; this.zoom = 1; this.request(); break;
        default: return;
      }
      e.preventDefault();
    });
  }

  orbit(dyaw, dpitch) {
    this.yaw += dyaw;
    this.pitch = Math.max(-1.5, Math.min(1.5, this.pitch + dpitch));
    this.request();
  }

  setZoom(z) {
    this.zoom = Math.max(0.2, Math.min(20, z));
    this.request();
  }

  /**
   * The grasp to draw (a problem JSON), the contact forces (or null), its load, and
   * the forces' evidence (`{feasible, residuals, infeasibleLoad}`, or null), which the
   * description reports: a cone check alone does not make forces a grasp.
   */
  set(problem, forces, load, evidence) {
    this.problem = problem;
    this.forces = forces || null;
    this.load = load || (problem ? problem.load : null);
    this.evidence = evidence || null;
    this.request();
  }

  request() {
    if (this.pending) return;
    this.pending = true;
    requestAnimationFrame(() => {
      this.pending = false;
      this.draw();
    });
  }

  draw() {
    const c = this.canvas;
    const dpr = window.devicePixelRatio || 1;
    const w = Math.max(1, Math.round(c.clientWidth * dpr));
    const h = Math.max(1, Math.round(c.clientHeight * dpr));
    if (c.width !== w || c.height !== h) {
      c.width = w;
      c.height = h;
    }
    const ctx = c.getContext('2d');
    ctx.fillStyle = COLOURS.background;
    ctx.fillRect(0, 0, w, h);
    const problem = this.problem;
    if (!problem || !Array.isArray(problem.contacts) || problem.contacts.length === 0) {
      ctx.fillStyle = '#555';
      ctx.font = `${14 * dpr}px system-ui, sans-serif`;
      ctx.fillText('No grasp yet: choose an example or paste a problem.', 12 * dpr, 24 * dpr);
      this.describe('No grasp to show.');
      return;
    }
    const contacts = problem.contacts.filter((k) => isVec(k.position) && isVec(k.normal) && norm(k.normal) > 0);
    if (contacts.length === 0) {
      this.describe('The problem has no drawable contact.');
      return;
    }
    const load = this.load || {};
    const loadPoint = isVec(load.point) ? load.point : [0, 0, 0];
    const loadForce = isVec(load.force) ? load.force : [0, 0, 0];
    const loadTorque = isVec(load.torque) ? load.torque : [0, 0, 0];

    // The frame: the mean contact position, the spread about it.
    const centre = mul(contacts.reduce((s, k) => add(s, k.position), [0, 0, 0]), 1 / contacts.length);
    let spread = 0;
    for (const k of contacts) spread = Math.max(spread, norm(sub(k.position, centre)));
    spread = Math.max(spread, norm(sub(loadPoint, centre)) * 0.6, 1e-9);
    if (!(spread > 1e-9)) spread = 1;
    const coneHeight = 0.3 * spread;
    const forces = this.forces && this.forces.length === problem.contacts.length ? this.forces : null;
    // One scale for every arrow: the largest contact force is 0.45 of the spread, and
    // the load's arrow at most 1.35 (a load far larger than the forces stays in view).
    const loadMagnitude = norm(loadForce);
    let largest = 0;
    if (forces) for (const f of forces) if (isVec(f.force)) largest = Math.max(largest, norm(f.force));
    const forceScale = Math.max(largest, loadMagnitude / 3);
    const arrowScale = forceScale > 0 ? (0.45 * spread) / forceScale : 0;
    const viol = forces ? violations(problem, forces) : null;
    const tol = 1e-7 * (Math.max(loadMagnitude, largest) || 1);

    const prims = [];
    const line = (pts, style) => prims.push({ kind: 'line', pts, ...style });
    const arrow = (from, to, style) => prims.push({ kind: 'arrow', pts: [from, to], ...style });
    const dotAt = (p, style) => prims.push({ kind: 'dot', pts: [p], ...style });
    const label = (p, text, style) => prims.push({ kind: 'text', pts: [p], text, ...style });

    // A small axis triad at the centre, for orientation.
    for (const [axis, colour, name] of [[[1, 0, 0], COLOURS.x, 'x'], [[0, 1, 0], COLOURS.y, 'y'], [[0, 0, 1], COLOURS.z, 'z']]) {
      const tip = add(centre, mul(axis, 0.25 * spread));
      line([centre, tip], { colour, width: 1, dash: [2, 2] });
      label(tip, name, { colour });
    }

    let worst = 0;
    const counts = { soft: 0, torsion: 0, capped: 0, frictionless: 0 };
    problem.contacts.forEach((k, i) => {
      if (!isVec(k.position) || !isVec(k.normal) || !(norm(k.normal) > 0)) return;
      const frame = contactFrame(k);
      const { n, t1, t2, mu1, mu2 } = frame;
      const p = k.position;
      const v = viol ? viol[i] : { friction: 0, limit: 0, torque: 0 };
      const coneBad = v.friction > tol;
      const limitBad = v.limit > tol;
      const torqueBad = v.torque > tol;
      if (coneBad || limitBad || torqueBad) worst++;
      const coneStyle = coneBad ? { colour: COLOURS.violated, width: 2.5 } : { colour: COLOURS.cone, width: 1 };
      // A force limit caps the cone where the normal force reaches it, to the arrows'
      // scale (kept between 0.1 and 0.8 of the spread, so that it stays a cone in view).
      let height = coneHeight;
      const capped = frame.maxNormal != null && !frame.frictionless;
      if (capped && arrowScale > 0) height = Math.min(0.8 * spread, Math.max(0.1 * spread, frame.maxNormal * arrowScale));
      const base = add(p, mul(n, height));
      if (frame.frictionless) {
        // No cone: the force can only be along the normal, drawn as its line.
        counts.frictionless++;
        line([p, base], { ...coneStyle, width: coneBad ? 2.5 : 1.5 });
      } else {
        const ring = [];
        const segments = 32;
        for (let s = 0; s <= segments; s++) {
          const a = (2 * Math.PI * s) / segments;
          ring.push(add(base, add(mul(t1, height * mu1 * Math.cos(a)), mul(t2, height * mu2 * Math.sin(a)))));
        }
        // The ring in quarters, so that painter's order can put each behind or before the rest.
        for (let q = 0; q < 4; q++) line(ring.slice(q * 8, q * 8 + 9), coneStyle);
        for (let g = 0; g < 4; g++) line([p, ring[g * 8]], coneStyle);
        if (capped) {
          // The lid: the ring drawn heavy, and two diameters across it.
          counts.capped++;
          const lid = limitBad ? { colour: COLOURS.violated, width: 3 } : { colour: COLOURS.cone, width: 2 };
          for (let q = 0; q < 4; q++) line(ring.slice(q * 8, q * 8 + 9), lid);
          line([ring[0], ring[16]], { ...lid, width: 1 });
          line([ring[8], ring[24]], { ...lid, width: 1 });
        }
      }
      if (frame.gamma > 0) {
        // The soft finger's patch: a dotted ring about the normal near the contact, of
        // radius gamma (a length), kept visible at any scale.
        counts.soft++;
        const radius = Math.min(0.25 * spread, Math.max(0.06 * spread, frame.gamma));
        const centre = add(p, mul(n, 0.04 * spread));
        const at = (a) => add(centre, add(mul(t1, radius * Math.cos(a)), mul(t2, radius * Math.sin(a))));
        const patch = [];
        for (let s = 0; s <= 24; s++) patch.push(at((2 * Math.PI * s) / 24));
        line(patch, { colour: coneBad ? COLOURS.violated : COLOURS.cone, width: 1, dash: [1, 3] });
        const f = forces && forces[i];
        const tau = f && typeof f.torsion === 'number' ? f.torsion : 0;
        if (f && tau !== 0 && Math.abs(tau) > 1e-9 * frame.gamma * (Math.abs(f.normal_force) || 1)) {
          // The torsion: a curved arrow along the ring, turning by the right hand about
          // the normal (counter-clockwise seen from its tip for tau_n > 0), its sweep the
          // share of what the cone allows, |tau_n| / (gamma r_n), from 30 to 330 degrees.
          counts.torsion++;
          const share = f.normal_force > 0 ? Math.min(1, Math.abs(tau) / (frame.gamma * f.normal_force)) : 1;
          const sweep = (Math.PI / 6 + (5 * Math.PI * share) / 3) * Math.sign(tau);
          const steps = 24;
          const arc = [];
          for (let s = 0; s <= steps; s++) arc.push(at((sweep * s) / steps));
          const style = { colour: coneBad ? COLOURS.violated : COLOURS.torsion, width: 2.5 };
          line(arc.slice(0, steps), style);
          arrow(arc[steps - 1], arc[steps], { ...style, head: 9 });
        }
      }
      if (!frame.frictionless) arrow(p, base, { colour: COLOURS.axis, width: 1, dash: [4, 3], head: 6 });
      dotAt(p, { colour: torqueBad ? COLOURS.violated : COLOURS.point, radius: torqueBad ? 5 : 3.5, square: torqueBad });
      const bad = coneBad || limitBad || torqueBad;
      const marks = `${i}${coneBad ? ' cone!' : ''}${limitBad ? ' limit!' : ''}${torqueBad ? ' τ!' : ''}`;
      label(sub(p, mul(n, 0.08 * spread)), marks, { colour: bad ? COLOURS.violated : COLOURS.text, bold: bad });
      if (forces && arrowScale > 0 && isVec(forces[i].force)) {
        const f = forces[i].force;
        if (norm(f) * arrowScale > 1e-6 * spread) arrow(p, add(p, mul(f, arrowScale)), { colour: COLOURS.force, width: 2.5, head: 10 });
      }
    });
    // For tests: how many contacts of each kind the picture shows.
    for (const [key, value] of Object.entries(counts)) this.canvas.dataset[key] = String(value);

    let loadTip = null;
    if (arrowScale > 0 && norm(loadForce) > 0) {
      loadTip = add(loadPoint, mul(loadForce, arrowScale));
      arrow(loadPoint, loadTip, { colour: COLOURS.load, width: 3, dash: [8, 4], head: 12 });
      label(add(loadPoint, mul(loadForce, arrowScale * 1.08)), 'load', { colour: COLOURS.load, bold: true });
    }
    if (norm(loadTorque) > 0) {
      const t = add(loadPoint, mul(unit(loadTorque), 0.4 * spread));
      arrow(loadPoint, t, { colour: COLOURS.load, width: 1.5, dash: [2, 3], head: 8, double: true });
      label(t, 'torque', { colour: COLOURS.load });
    }
    dotAt(loadPoint, { colour: COLOURS.load, radius: 4 });

    // The camera orbits the centre, far enough for a sphere about it holding every
    // point drawn to fit the view's shorter side (with a margin for the labels).
    // The sphere is centred on the box of those points, not on the contacts' mean: a
    // long load arrow on one side would otherwise leave the other half of the view empty.
    const lo = [Infinity, Infinity, Infinity];
    const hi = [-Infinity, -Infinity, -Infinity];
    for (const prim of prims) {
      for (const p of prim.pts) {
        for (let a = 0; a < 3; a++) {
          lo[a] = Math.min(lo[a], p[a]);
          hi[a] = Math.max(hi[a], p[a]);
        }
      }
    }
    const focus = mul(add(lo, hi), 0.5);
    let reach = 0.5 * spread;
    for (const prim of prims) for (const p of prim.pts) reach = Math.max(reach, norm(sub(p, focus)));
    const halfFov = (40 * Math.PI) / 360;
    const dist = (1.1 * reach) / Math.sin(halfFov) / this.zoom;
    const eye = add(focus, mul([Math.cos(this.pitch) * Math.cos(this.yaw), Math.cos(this.pitch) * Math.sin(this.yaw), Math.sin(this.pitch)], dist));
    const fwd = unit(sub(focus, eye));
    let right = cross(fwd, [0, 0, 1]);
    if (norm(right) < 1e-9) right = [1, 0, 0];
    right = unit(right);
    const up = cross(right, fwd);
    const focal = (0.5 * Math.min(w, h)) / Math.tan(halfFov);
    const near = 0.02 * spread;
    const project = (p) => {
      const v = sub(p, eye);
      const z = dot(v, fwd);
      return [w / 2 + (focal * dot(v, right)) / z, h / 2 - (focal * dot(v, up)) / z, z];
    };

    // For tests: where the load arrow runs on the canvas, in CSS pixels.
    if (loadTip) {
      const [a, b] = [project(loadPoint), project(loadTip)];
      this.canvas.dataset.loadArrow = JSON.stringify([a[0] / dpr, a[1] / dpr, b[0] / dpr, b[1] / dpr]);
    } else delete this.canvas.dataset.loadArrow;

    // Project, sort far to near, draw.
    const drawn = [];
    for (const prim of prims) {
      const pts = prim.pts.map(project);
      if (pts.some((q) => q[2] < near)) continue;
      prim.screen = pts;
      prim.depth = pts.reduce((s, q) => s + q[2], 0) / pts.length;
      drawn.push(prim);
    }
    drawn.sort((a, b) => b.depth - a.depth || (a.kind === 'text') - (b.kind === 'text'));
    ctx.lineCap = 'round';
    ctx.lineJoin = 'round';
    for (const prim of drawn) {
      const s = prim.screen;
      ctx.strokeStyle = prim.colour;
      ctx.fillStyle = prim.colour;
      ctx.lineWidth = (prim.width || 1) * dpr;
      ctx.setLineDash((prim.dash || []).map((d) => d * dpr));
      if (prim.kind === 'line' || prim.kind === 'arrow') {
        ctx.beginPath();
        ctx.moveTo(s[0][0], s[0][1]);
        for (let i = 1; i < s.length; i++) ctx.lineTo(s[i][0], s[i][1]);
        ctx.stroke();
        ctx.setLineDash([]);
        if (prim.kind === 'arrow') {
          this.head(ctx, s[0], s[1], (prim.head || 8) * dpr);
          if (prim.double) this.head(ctx, s[1], s[0], (prim.head || 8) * dpr);
        }
      } else if (prim.kind === 'dot') {
        const r = (prim.radius || 3) * dpr;
        ctx.beginPath();
        if (prim.square) ctx.rect(s[0][0] - r, s[0][1] - r, 2 * r, 2 * r);
        else ctx.arc(s[0][0], s[0][1], r, 0, 2 * Math.PI);
        ctx.fill();
      } else if (prim.kind === 'text') {
        ctx.font = `${prim.bold ? 'bold ' : ''}${12 * dpr}px system-ui, sans-serif`;
        ctx.fillText(prim.text, s[0][0] + 4 * dpr, s[0][1] - 4 * dpr);
      }
    }
    ctx.setLineDash([]);
    this.canvas.dataset.drawn = String(drawn.length);
    const n = problem.contacts.length;
    this.describe(`${n} contact${n === 1 ? '' : 's'}${this.forcesText(forces, worst)}. Drag or use the arrow keys to orbit, the wheel or +/- to zoom, Home to reset.`);
  }

  /** What the description says of the forces: only what their evidence supports. */
  forcesText(forces, worst) {
    const e = this.evidence;
    if (e && e.infeasibleLoad) {
      return forces ? ', the closest forces shown: no grasp inside the cones and torque limits balances this load' : ', no forces: no grasp inside the cones and torque limits balances this load';
    }
    if (!forces) return ', no forces yet';
    const cones = worst ? `; ${worst} contact${worst === 1 ? '' : 's'} violating a cone, force or torque limit` : '';
    if (e && e.feasible === true) return `, forces shown${cones || ': a valid grasp, balancing the load inside every cone and torque limit'}`;
    if (e && e.feasible === false) {
      const r = e.residuals || {};
      const fmt = (v) => (typeof v === 'number' ? Number(v.toPrecision(2)).toString() : '—');
      const limit = typeof r.force_limit === 'number' ? `, force limit ${fmt(r.force_limit)}` : '';
      return `, forces shown: not a valid grasp (residuals: equilibrium ${fmt(r.equilibrium)}, friction ${fmt(r.friction)}, torque ${fmt(r.torque)}${limit})${cones}`;
    }
    return `, forces shown${cones || ', inside their cones and torque limits'}`;
  }

  head(ctx, from, to, size) {
    const dx = to[0] - from[0];
    const dy = to[1] - from[1];
    const len = Math.hypot(dx, dy);
    if (len < 1) return;
    const ux = dx / len;
    const uy = dy / len;
    const s = Math.min(size, len * 0.5);
    ctx.beginPath();
    ctx.moveTo(to[0], to[1]);
    ctx.lineTo(to[0] - ux * s - uy * s * 0.45, to[1] - uy * s + ux * s * 0.45);
    ctx.lineTo(to[0] - ux * s + uy * s * 0.45, to[1] - uy * s - ux * s * 0.45);
    ctx.closePath();
    ctx.fill();
  }
}
