// One job's convergence curve in bounded memory. A job may stream 100,000 generations
// a second for hours; the page keeps at most about `cap` live points per job: when
// they fill, the stride doubles and the live points off the new stride go (every
// other one), so memory stays bounded however long the job runs while the curve keeps
// its shape. The history's points (the server's own decimated trace, at most 2048 per
// load version) and each load's first point are pinned. The newest record is always
// drawn (`tail`), whether or not it falls on the stride. Pure: no DOM.

export const FIELDS = ['gen', 'norm', 'normal', 'pop', 'viol', 'evals', 'elapsed', 'lv', 'improved'];

const num = (v) => (typeof v === 'number' && Number.isFinite(v) ? v : null);

/**
 * The server's `check::FEASIBILITY_TOLERANCE`: a record's `violation` (the best string's
 * worst residual relative to the load's force scale) at most this means its forces
 * count as feasible.
 */
export const FEASIBILITY_TOLERANCE = 1e-9;

/** Whether a record's violation says its best string is feasible (null: unknown, not feasible). */
export const feasibleViolation = (v) => typeof v === 'number' && v <= FEASIBILITY_TOLERANCE;

/**
 * What the chart draws of one job's best norm, split by feasibility, per point:
 * `feasible` is the best norm so far among the feasible points of the same load version
 * (null before the first): it never rises within a load. `infeasible` is the norm of an
 * infeasible best string, shown only until the load's first feasible point: such a norm
 * is not an answer (the forces do not balance the load, or leave a cone or a torque
 * limit) and may lie below the certified optimum, so the chart marks it apart instead of
 * joining it to the line. `y`, `viol` and `lv` are aligned columns (nulls allowed).
 */
export function bestSoFar(y, viol, lv) {
  const n = y.length;
  const feasible = new Array(n).fill(null);
  const infeasible = new Array(n).fill(null);
  let version = null;
  let best = null;
  for (let i = 0; i < n; i++) {
    if (lv[i] !== version) {
      version = lv[i];
      best = null;
    }
    const v = y[i];
    if (typeof v !== 'number' || !Number.isFinite(v)) {
      feasible[i] = best;
      continue;
    }
    if (feasibleViolation(viol[i])) {
      if (best == null || v < best) best = v;
      feasible[i] = best;
    } else if (best == null) {
      infeasible[i] = v;
    } else {
      feasible[i] = best;
    }
  }
  return { feasible, infeasible };
}

/**
 * A load's certified optimum as the chart uses it, `{value, status}`, from an exact
 * Solution or a history Answer (`{status, norm, normal_norm}`): the value of the job's
 * objective norm (`objective` is an Optimum's `of`: `norm` or `normal_norm`), null when
 * the load is infeasible.
 */
export function optimumFromAnswer(answer, objective = 'norm') {
  if (!answer) return null;
  const value = objective === 'normal_norm' ? answer.normal_norm : answer.norm;
  const ok = answer.status !== 'infeasible' && typeof value === 'number' && Number.isFinite(value);
  return { value: ok ? value : null, status: answer.status || null };
}

export class Series {
  constructor(cap = 4096) {
    this.cap = cap;
    /** Which norm the job minimises (an Optimum's `of`): `norm` or `normal_norm`. */
    this.objective = 'norm';
    this.reset();
  }

  reset() {
    for (const f of FIELDS) this[f] = [];
    this.pinned = [];
    this.live = 0;
    this.stride = 1;
    this.tail = null;
    this.dropped = 0;
    /** Load versions: {version, fromGeneration, optimum: {value, status}|null, load}. */
    this.loads = new Map();
  }

  get length() {
    return this.gen.length;
  }

  lastGeneration() {
    if (this.tail) return this.tail.gen;
    const n = this.gen.length;
    return n ? this.gen[n - 1] : -1;
  }

  lastLoadVersion() {
    if (this.tail) return this.tail.lv;
    const n = this.lv.length;
    return n ? this.lv[n - 1] : 0;
  }

  push(rec, pinned) {
    this.gen.push(rec.gen);
    this.norm.push(rec.norm);
    this.normal.push(rec.normal);
    this.pop.push(rec.pop);
    this.viol.push(rec.viol);
    this.evals.push(rec.evals);
    this.elapsed.push(rec.elapsed);
    this.lv.push(rec.lv);
    this.improved.push(rec.improved);
    this.pinned.push(pinned);
    if (!pinned) this.live++;
  }

  /** Replaces everything with a job's history (GET .../history, or a snapshot's). */
  fromHistory(history) {
    this.reset();
    if (!history || !Array.isArray(history.loads)) return;
    for (const load of history.loads) {
      const version = load.load_version;
      this.loads.set(version, {
        version,
        fromGeneration: load.from_generation,
        optimum: optimumFromAnswer(load.optimum, this.objective),
        load: load.load || null,
      });
      for (const p of load.points || []) this.addHistoryPoint(p, version);
      if (load.latest) this.addHistoryPoint(load.latest, version);
    }
  }

  addHistoryPoint(p, version) {
    const gen = p.generation;
    if (!(gen > this.lastGeneration())) return;
    this.push(
      {
        gen,
        norm: num(p.best_norm),
        normal: num(p.best_normal_norm),
        pop: num(p.population),
        viol: num(p.violation),
        evals: num(p.evaluations),
        elapsed: num(p.elapsed_ms),
        lv: version,
        improved: !!p.improved,
      },
      true,
    );
  }

  /** A `progress` event's record. Returns false when it was not newer than the curve. */
  addProgress(p) {
    const gen = p.generation;
    if (!(gen > this.lastGeneration())) return false;
    const rec = {
      gen,
      norm: num(p.best_norm),
      normal: num(p.best_normal_norm),
      pop: num(p.population),
      viol: num(p.violation),
      evals: num(p.evaluations),
      elapsed: num(p.elapsed_ms),
      lv: p.load_version || 0,
      improved: false,
    };
    const n = this.gen.length;
    const newLoad = n === 0 || this.lv[n - 1] !== rec.lv;
    if (newLoad || gen % this.stride === 0) {
      this.tail = null;
      this.push(rec, newLoad);
      if (this.live > this.cap) this.compact();
    } else {
      this.tail = rec;
    }
    return true;
  }

  /** Doubles the stride until the live points fill at most half the cap again. */
  compact() {
    while (this.live > this.cap / 2) {
      this.stride *= 2;
      this.filter((i) => this.pinned[i] || this.gen[i] % this.stride === 0);
    }
    // Pinned points are bounded by the server's history (and one per load change);
    // should load changes alone fill the budget, every other pinned point goes too.
    while (this.gen.length > 4 * this.cap) {
      let k = 0;
      this.filter((i) => !this.pinned[i] || k++ % 2 === 0 || i === this.gen.length - 1);
    }
  }

  filter(keep) {
    const n = this.gen.length;
    const idx = [];
    for (let i = 0; i < n; i++) if (keep(i)) idx.push(i);
    this.dropped += n - idx.length;
    for (const f of [...FIELDS, 'pinned']) {
      const old = this[f];
      this[f] = idx.map((i) => old[i]);
    }
    this.live = 0;
    for (const p of this.pinned) if (!p) this.live++;
  }

  setLoad(version, fromGeneration, load) {
    const prev = this.loads.get(version);
    this.loads.set(version, {
      version,
      fromGeneration,
      optimum: prev ? prev.optimum : null,
      load: load || (prev ? prev.load : null),
    });
    while (this.loads.size > 64) this.loads.delete(this.loads.keys().next().value);
  }

  /** Sets a load's optimum, `{value, status}` (optimumFromAnswer). */
  setOptimum(version, optimum) {
    const prev = this.loads.get(version);
    this.loads.set(version, {
      version,
      fromGeneration: prev ? prev.fromGeneration : null,
      optimum,
      load: prev ? prev.load : null,
    });
  }

  optimum(version) {
    const l = this.loads.get(version);
    return l ? l.optimum : null;
  }

  /** The value of the objective's norm in column form: `normal` under objective normal. */
  objectiveColumn(cols) {
    return this.objective === 'normal_norm' ? cols.normal : cols.norm;
  }

  /** The columns to draw, the tail included: `{gen, norm, normal, ...}` arrays. */
  columns() {
    const out = {};
    for (const f of FIELDS) out[f] = this.tail ? this[f].concat([this.tail[f]]) : this[f];
    return out;
  }
}

/**
 * Merges several series' generation axes into one (uPlot draws aligned columns): the
 * sorted union of their generations and, per series, the index of each union
 * generation in it (or -1).
 */
export function alignGenerations(gens) {
  if (gens.length === 1) {
    const g = gens[0];
    return { x: g, index: [g.map((_, i) => i)] };
  }
  const pos = gens.map(() => 0);
  const x = [];
  const index = gens.map(() => []);
  for (;;) {
    let next = Infinity;
    for (let k = 0; k < gens.length; k++) if (pos[k] < gens[k].length && gens[k][pos[k]] < next) next = gens[k][pos[k]];
    if (next === Infinity) break;
    x.push(next);
    for (let k = 0; k < gens.length; k++) {
      if (pos[k] < gens[k].length && gens[k][pos[k]] === next) index[k].push(pos[k]++);
      else index[k].push(-1);
    }
  }
  return { x, index };
}
