// The convergence chart: uPlot (vendored, web/vendor/uplot) drawing each job's best
// norm per generation against its certified optimum (a step line, one level per load
// version), the relative gap on a log axis, and on demand the population and the
// best string's constraint violation. Load changes are marked with their version and
// new optimum; hovering (or the arrow keys when the chart has focus) shows the record.
//
// A job's line is its best norm so far among feasible strings (series.js bestSoFar):
// it never rises within a load. Before a load's first feasible string, the best
// string's norm is drawn as hollow markers of the job's colour, apart from the line,
// and named "infeasible" in the legend: such a norm is no answer and may lie below the
// certified optimum.

import uPlot from './vendor/uplot/uPlot.esm.js';
import { alignGenerations, bestSoFar, feasibleViolation } from './series.js';
import { fmtAxis, fmtGap, fmtInt, fmtNorm, fmtShort } from './format.js';

// Okabe-Ito: distinct for the common colour-vision deficiencies; every job also has a
// line dash of its own, so that colour is never the only cue.
export const JOB_COLOURS = ['#0072B2', '#E69F00', '#009E73', '#CC79A7', '#56B4E9', '#D55E00'];
export const JOB_DASHES = [[], [10, 4], [2, 3], [10, 3, 2, 3], [6, 6], [1, 5]];
const OPTIMUM = '#000000';
const POPULATION = '#666666';
const VIOLATION = '#D55E00';

function alpha(hex, a) {
  const n = parseInt(hex.slice(1), 16);
  return `rgba(${(n >> 16) & 255},${(n >> 8) & 255},${n & 255},${a})`;
}

export class ConvergenceChart {
  /**
   * `container`: where the chart goes; `recordEl`: where the hovered record is written.
   */
  constructor(container, recordEl, options = {}) {
    this.container = container;
    this.recordEl = recordEl;
    this.jobs = [];
    this.options = { gap: true, population: false, violation: false, logNorm: true, logGenerations: false, ...options };
    this.plot = null;
    this.layoutKey = '';
    this.data = null;
    this.rows = null;
    container.tabIndex = 0;
    container.addEventListener('keydown', (e) => this.onKey(e));
    new ResizeObserver(() => this.resize()).observe(container);
  }

  /** `jobs`: [{id, label, series}], the main job first. */
  setJobs(jobs) {
    this.jobs = jobs;
  }

  setOptions(options) {
    Object.assign(this.options, options);
  }

  size() {
    const width = Math.max(280, this.container.clientWidth - 4);
    return { width, height: Math.max(220, Math.min(380, Math.round(width * 0.45))) };
  }

  /** Whether the chart is too narrow for more than one right axis. */
  narrow() {
    return this.container.clientWidth < 600;
  }

  resize() {
    if (!this.plot) return;
    if (this.narrow() !== this.wasNarrow) this.update();
    else this.plot.setSize(this.size());
  }

  layout() {
    const o = this.options;
    const series = [{ label: 'generation', value: (u, v) => fmtInt(v) }];
    const roles = [];
    this.jobs.forEach((job, k) => {
      const colour = JOB_COLOURS[k % JOB_COLOURS.length];
      const dash = JOB_DASHES[k % JOB_DASHES.length];
      const norm = job.series.objective === 'normal_norm' ? '‖r_n‖' : '‖r‖';
      series.push({
        label: `${job.label}: best feasible ${norm}`,
        scale: 'norm',
        stroke: colour,
        width: 2,
        dash,
        spanGaps: true,
        points: { show: false },
        value: (u, v) => fmtShort(v, 8),
      });
      roles.push({ kind: 'norm', job: k });
      series.push({
        label: `${job.label}: infeasible ${norm}`,
        scale: 'norm',
        stroke: colour,
        width: 1.5,
        paths: () => null,
        points: { show: true, size: 6, width: 1.5, stroke: colour, fill: '#ffffff' },
        value: (u, v) => fmtShort(v, 8),
      });
      roles.push({ kind: 'infeasible', job: k });
      if (k === 0) {
        series.push({
          label: 'certified optimum',
          scale: 'norm',
          stroke: OPTIMUM,
          width: 1.5,
          dash: [6, 3],
          spanGaps: false,
          points: { show: false },
          paths: uPlot.paths.stepped({ align: 1 }),
          value: (u, v) => fmtShort(v, 8),
        });
        roles.push({ kind: 'optimum', job: 0 });
      }
      if (o.gap) {
        series.push({
          label: `${job.label}: relative gap`,
          scale: 'gap',
          stroke: alpha(colour, 0.75),
          width: 1,
          dash: k === 0 ? [4, 2] : dash,
          spanGaps: true,
          points: { show: false },
          value: (u, v) => fmtGap(v),
        });
        roles.push({ kind: 'gap', job: k });
      }
    });
    if (this.jobs.length && o.population) {
      series.push({
        label: 'population',
        scale: 'pop',
        stroke: POPULATION,
        width: 1,
        dash: [1, 3],
        spanGaps: true,
        points: { show: false },
        value: (u, v) => fmtInt(v),
      });
      roles.push({ kind: 'pop', job: 0 });
    }
    if (this.jobs.length && o.violation) {
      series.push({
        label: 'violation',
        scale: 'viol',
        stroke: VIOLATION,
        width: 1,
        dash: [6, 2, 1, 2],
        spanGaps: true,
        points: { show: false },
        value: (u, v) => fmtShort(v, 3),
      });
      roles.push({ kind: 'viol', job: 0 });
    }
    const axisFont = '12px system-ui, sans-serif';
    const logValues = (u, splits) => splits.map((v) => (v == null ? '' : v.toExponential(0)));
    const axes = [
      // Compact labels (100k, 1M): a long generation number at the right end ran into
      // the right axis' lowest label.
      { label: o.logGenerations ? 'generation (log)' : 'generation', font: axisFont, labelFont: axisFont, values: (u, splits) => splits.map((v) => (v == null ? '' : fmtAxis(v))) },
      { scale: 'norm', label: o.logNorm ? 'norm (log)' : 'norm', font: axisFont, labelFont: axisFont, size: 60, values: (u, splits) => splits.map((v) => (v == null ? '' : fmtShort(v, 4))) },
    ];
    const right = [];
    if (o.gap) right.push({ scale: 'gap', side: 1, label: 'relative gap (log)', font: axisFont, labelFont: axisFont, size: 60, grid: { show: false }, splits: decades, values: logValues });
    if (o.population) right.push({ scale: 'pop', side: 1, label: 'population', font: axisFont, labelFont: axisFont, size: 55, grid: { show: false } });
    if (o.violation) right.push({ scale: 'viol', side: 1, label: 'violation (log)', font: axisFont, labelFont: axisFont, size: 60, grid: { show: false }, splits: decades, values: logValues });
    // On a narrow screen three right axes left the plot no width: there only the first
    // is drawn (the others' series still are, and the legend and the record give their values).
    right.forEach((axis, k) => axes.push(this.narrow() && k > 0 ? { ...axis, show: false } : axis));
    return { series, roles, axes };
  }

  /** Rebuilds the data from the jobs' series and draws; rebuilds the chart when its layout changed. */
  update() {
    this.wasNarrow = this.narrow();
    const key = JSON.stringify([this.options, this.wasNarrow, this.jobs.map((j) => [j.id, j.label, j.series.objective])]);
    const { series, roles, axes } = this.layout();
    const o = this.options;
    const data = this.buildData(roles);
    if (!this.plot || key !== this.layoutKey) {
      if (this.plot) this.plot.destroy();
      this.layoutKey = key;
      this.roles = roles;
      const self = this;
      this.plot = new uPlot(
        {
          ...this.size(),
          series,
          axes,
          scales: {
            x: o.logGenerations ? { time: false, distr: 3, log: 10 } : { time: false },
            norm: o.logNorm ? { distr: 3, log: 10 } : { auto: true },
            gap: { distr: 3, log: 10, range: paddedLogRange },
            pop: { auto: true },
            viol: { distr: 3, log: 10, range: paddedLogRange },
          },
          legend: { live: true },
          cursor: { drag: { x: true, y: false }, focus: { prox: 16 } },
          hooks: {
            draw: [(u) => self.drawLoadMarks(u)],
            setCursor: [(u) => self.showRecord(u.cursor.idx)],
          },
        },
        data,
        this.container,
      );
    } else {
      this.plot.setData(data);
    }
    this.data = data;
    const main = this.jobs[0];
    this.container.dataset.points = String(main ? main.series.length + (main.series.tail ? 1 : 0) : 0);
    this.container.dataset.stride = String(main ? main.series.stride : 1);
    this.container.dataset.lastGeneration = String(main ? main.series.lastGeneration() : -1);
  }

  buildData(roles) {
    const cols = this.jobs.map((j) => j.series.columns());
    let { x, index } = alignGenerations(cols.map((c) => c.gen));
    if (this.options.logGenerations && x.length && x[0] <= 0) {
      // A log axis has no generation 0.
      let k = 0;
      while (k < x.length && x[k] <= 0) k++;
      x = x.slice(k);
      index = index.map((ix) => ix.slice(k));
    }
    const n = x.length;
    this.rows = { x, index, cols };
    const out = [x];
    const bests = this.jobs.map((job, k) => bestSoFar(job.series.objectiveColumn(cols[k]), cols[k].viol, cols[k].lv));
    this.bests = bests;
    for (const role of roles) {
      const k = role.job;
      const job = this.jobs[k];
      const c = cols[k];
      const idx = index[k];
      const best = bests[k];
      const col = new Array(n);
      // The load version in force at each row (carried over rows this job has no point at).
      let lv = c.lv.length ? c.lv[0] : 0;
      for (let j = 0; j < n; j++) {
        const i = idx[j];
        if (i >= 0) lv = c.lv[i];
        const opt = job.series.optimum(lv);
        const optValue = opt ? opt.value : null;
        switch (role.kind) {
          case 'norm':
            col[j] = i >= 0 ? best.feasible[i] : null;
            break;
          case 'infeasible':
            col[j] = i >= 0 ? best.infeasible[i] : null;
            break;
          case 'optimum':
            col[j] = optValue;
            break;
          case 'gap': {
            // Of the feasible best only: an infeasible string's "gap" means nothing.
            const v = i >= 0 ? best.feasible[i] : null;
            const g = v != null && optValue ? (v - optValue) / optValue : null;
            col[j] = g != null && g > 0 ? g : null;
            break;
          }
          case 'pop':
            col[j] = i >= 0 ? c.pop[i] : null;
            break;
          case 'viol': {
            const v = i >= 0 ? c.viol[i] : null;
            col[j] = v != null && v > 0 ? v : null;
            break;
          }
          default:
            col[j] = null;
        }
      }
      out.push(col);
    }
    return out;
  }

  drawLoadMarks(u) {
    const main = this.jobs[0];
    if (!main) return;
    const ctx = u.ctx;
    const { left, top, width, height } = u.bbox;
    const dpr = window.devicePixelRatio || 1;
    ctx.save();
    ctx.beginPath();
    ctx.rect(left, top, width, height);
    ctx.clip();
    ctx.font = `${Math.round(11 * dpr)}px system-ui, sans-serif`;
    ctx.textBaseline = 'top';
    let row = 0;
    const placed = [];
    for (const load of main.series.loads.values()) {
      if (load.version === 0 || load.fromGeneration == null) continue;
      const px = u.valToPos(load.fromGeneration, 'x', true);
      if (!(px >= left && px <= left + width)) continue;
      ctx.strokeStyle = '#444';
      ctx.lineWidth = dpr;
      ctx.setLineDash([3 * dpr, 3 * dpr]);
      ctx.beginPath();
      ctx.moveTo(px, top);
      ctx.lineTo(px, top + height);
      ctx.stroke();
      ctx.setLineDash([]);
      const opt = load.optimum;
      const text = `load v${load.version}` + (opt ? (opt.value != null ? ` · optimum ${fmtShort(opt.value, 7)}` : ` · ${opt.status}`) : '');
      ctx.fillStyle = 'rgba(255,255,255,0.85)';
      const tw = ctx.measureText(text).width;
      const ty = top + 4 * dpr + (row % 3) * 14 * dpr;
      // Right of the line when it fits, else left of it: a change late in the run was
      // labelled past the plot's right edge, and cut.
      let bx = px + 3 * dpr;
      if (bx + tw + 4 * dpr > left + width) bx = Math.max(left, px - 3 * dpr - tw - 4 * dpr);
      ctx.fillRect(bx, ty - dpr, tw + 4 * dpr, 13 * dpr);
      ctx.fillStyle = '#000';
      ctx.fillText(text, bx + 2 * dpr, ty);
      placed.push({ version: load.version, text, left: bx / dpr, right: (bx + tw + 4 * dpr) / dpr });
      row++;
    }
    ctx.restore();
    // For tests: where each label went, in CSS pixels of the canvas, and the plot's box.
    this.container.dataset.marks = JSON.stringify({ plot: { left: left / dpr, right: (left + width) / dpr }, labels: placed });
  }

  /** Writes the record under the cursor (row `idx` of the aligned data). */
  showRecord(idx) {
    if (!this.recordEl) return;
    if (idx == null || !this.rows || idx >= this.rows.x.length) {
      this.recordEl.textContent = 'Hover over the chart (or focus it and use the arrow keys) to read a generation’s record.';
      return;
    }
    const parts = [`generation ${fmtInt(this.rows.x[idx])}`];
    this.jobs.forEach((job, k) => {
      const i = this.rows.index[k][idx];
      if (i < 0) return;
      const c = this.rows.cols[k];
      const opt = job.series.optimum(c.lv[i]);
      const y = job.series.objectiveColumn(c)[i];
      const bits = [`best ‖r‖ ${fmtShort(c.norm[i], 10)}`, `‖r_n‖ ${fmtShort(c.normal[i], 10)}`];
      if (!feasibleViolation(c.viol[i])) bits.push('infeasible (no answer yet)');
      else if (this.bests && this.bests[k].feasible[i] != null && this.bests[k].feasible[i] !== y[i]) bits.push(`best so far ${fmtShort(this.bests[k].feasible[i], 10)}`);
      if (opt && opt.value != null) bits.push(`optimum ${fmtShort(opt.value, 10)}`, `gap ${y != null ? fmtGap((y - opt.value) / opt.value) : '—'}`);
      if (c.pop[i] != null) bits.push(`population ${fmtInt(c.pop[i])}`);
      bits.push(`violation ${fmtShort(c.viol[i], 3)}`);
      if (c.evals[i] != null) bits.push(`evaluations ${fmtInt(c.evals[i])}`);
      if (c.elapsed[i] != null) bits.push(`${fmtShort(c.elapsed[i], 5)} ms`);
      bits.push(`load v${c.lv[i]}`);
      if (c.improved[i]) bits.push('improved');
      parts.push(`${job.label}: ${bits.join(', ')}`);
    });
    this.recordEl.textContent = parts.join(' — ');
  }

  onKey(e) {
    const u = this.plot;
    if (!u || !this.rows || this.rows.x.length === 0) return;
    const n = this.rows.x.length;
    let idx = u.cursor.idx == null ? n - 1 : u.cursor.idx;
    const step = e.shiftKey ? Math.max(1, Math.round(n / 20)) : 1;
    if (e.key === 'ArrowLeft') idx -= step;
    else if (e.key === 'ArrowRight') idx += step;
    else if (e.key === 'Home') idx = 0;
    else if (e.key === 'End') idx = n - 1;
    else return;
    e.preventDefault();
    idx = Math.max(0, Math.min(n - 1, idx));
    u.setCursor({ left: u.valToPos(this.rows.x[idx], 'x'), top: u.bbox.height / (2 * (window.devicePixelRatio || 1)) });
  }
}

/**
 * A log scale's range padded by half a decade (or 6% of its span) each side: its extreme decades' labels
 * sit inside the plot instead of on its edges, where the lowest one ran into the
 * generation axis' labels.
 */
function paddedLogRange(u, min, max) {
  if (!(min > 0) || !(max > 0)) return [1e-12, 1];
  // From the decades about the data, so that the extreme ticks (decades) are `pad` inside.
  const lo = Math.floor(Math.log10(min));
  const hi = Math.ceil(Math.log10(max));
  const pad = Math.max(0.5, 0.06 * (hi - lo));
  return [10 ** (lo - pad), 10 ** (hi + pad)];
}

/**
 * Decade ticks inside [min, max] only (every other one, or fewer, over a wide range):
 * uPlot's own log splits put a tick at every digit, a comb on a gap axis spanning 20
 * decades, and a decade outside the scale was drawn below the plot.
 */
function decades(u, axisIdx, min, max) {
  if (!(min > 0) || !(max > 0)) return [];
  const lo = Math.ceil(Math.log10(min) - 1e-9);
  const hi = Math.floor(Math.log10(max) + 1e-9);
  const step = Math.max(1, Math.ceil((hi - lo) / 8));
  const out = [];
  for (let e = lo; e <= hi; e += step) out.push(10 ** e);
  return out;
}

export { fmtNorm };
