// One job followed live: its event stream (read with fetch, so that the token can be
// sent), its state as GET shows it, and its convergence curve (series.js).
//
// Keeping up with a fast job: a `progress` event is parsed only when the curve keeps
// it (its generation on the curve's stride, or a new load version); otherwise only its
// raw text is kept as the newest record, parsed once per animation frame (`flush`).
// The stream itself is thinned with `?every=N` when the job runs faster than the page
// needs (about EVENTS_PER_SECOND events a second: ten frames a second need no more): the watcher reconnects with
// Last-Event-ID, so nothing is replayed and no snapshot is needed.

import { api, ApiError, authHeaders, errorFrom } from './api.js';
import { readEventStream } from './sse.js';
import { Series, feasibleViolation, optimumFromAnswer } from './series.js';

const EVENTS_PER_SECOND = 250;
const POLL_MS = 700;
const LIVE = new Set(['queued', 'running', 'cancelling']);
const FINISHED = new Set(['done', 'cancelled', 'failed']);

const sleep = (ms) => new Promise((resolve) => setTimeout(resolve, ms));

/** The integer after `key` in a JSON text, without parsing it (null when absent). */
function intAfter(text, key) {
  const at = text.indexOf(key);
  if (at < 0) return null;
  let i = at + key.length;
  while (text.charCodeAt(i) === 32) i++;
  let v = 0;
  let digits = 0;
  for (let c = text.charCodeAt(i); c >= 48 && c <= 57; c = text.charCodeAt(++i)) {
    v = v * 10 + (c - 48);
    digits++;
  }
  return digits ? v : null;
}

function pow2AtLeast(x) {
  let p = 1;
  while (p < x && p < 1 << 20) p *= 2;
  return p;
}

export class JobWatcher {
  constructor(id, { main, known, onChange, onError, every }) {
    this.id = id;
    this.main = main;
    this.known = known || null;
    this.onChange = onChange;
    this.onError = onError;
    // About two points per pixel of the chart's width: enough for its shape, cheap to redraw.
    this.series = new Series(main ? 2048 : 1024);
    if (this.known) this.series.objective = this.known.objective;
    this.view = null;
    this.problem = this.known ? this.known.problem : null;
    this.state = null;
    this.stateSeq = 0;
    this.lastProgress = null;
    this.latestRaw = null;
    this.lastGen = -1;
    this.solutions = new Map();
    this.final = null;
    this.putVersion = null;
    // `?every=N` on the page's address fixes the stream's thinning (benches/viewer).
    this.fixedEvery = Number.isInteger(every) && every >= 1 ? every : null;
    this.every = this.fixedEvery || 1;
    this.lastId = null;
    this.lagged = 0;
    this.events = 0;
    this.stopped = false;
    this.streamDone = false;
    // The server said it is restarting (a `shutdown` that resumes): the next open
    // stream clears the notice.
    this.restarting = false;
    this.conn = null;
    this.rateWindow = { t: performance.now(), gen: -1 };
    this.lastRetune = 0;
    this.historyFetchedAt = 0;
    this.currentLabel = this.label();
  }

  start() {
    this.refresh();
    this.loop();
    this.poll();
  }

  stop() {
    this.stopped = true;
    if (this.conn) this.conn.abort();
    clearTimeout(this.pollTimer);
  }

  poll() {
    clearTimeout(this.pollTimer);
    if (this.stopped) return;
    this.pollTimer = setTimeout(() => {
      if (this.state == null || LIVE.has(this.state)) this.refresh();
      this.retune();
      this.poll();
    }, POLL_MS);
  }

  // ------------------------------------------------------------ the stream

  async loop() {
    let backoff = 500;
    while (!this.stopped && !this.streamDone) {
      this.conn = new AbortController();
      const headers = { ...authHeaders() };
      if (this.lastId != null) headers['Last-Event-ID'] = this.lastId;
      let wait = backoff;
      try {
        const result = await readEventStream(api.eventsUrl(this.id, this.every), {
          headers,
          signal: this.conn.signal,
          onOpen: () => {
            backoff = 500;
            if (this.restarting) {
              // Back after the server's restart, resumed after the last event seen.
              this.restarting = false;
              if (this.main) this.onError(null);
            }
          },
          onEvent: (e) => this.onEvent(e),
          onChunk: () => this.onChange({ series: true }),
        });
        if (this.stopped) return;
        if (result.kind === 'aborted') continue; // retuned: reconnect at once
        if (result.kind === 'status') {
          if (result.status === 204) {
            this.streamDone = true;
            break;
          }
          const err = await errorFrom(result.response);
          if (err.status === 401 || err.status === 404) {
            this.onError(err);
            return;
          }
          if (err.status === 503 && err.retryAfter) wait = Math.max(wait, Number(err.retryAfter) * 1000 || 0);
          else if (err.status >= 400 && err.status < 500) {
            this.onError(err);
            return;
          }
        }
        if (this.streamDone) break;
      } catch (err) {
        if (this.stopped) return;
        // A network error: reconnect from the last event seen.
      }
      await sleep(wait);
      backoff = Math.min(backoff * 2, 10000);
    }
    this.refresh();
  }

  onEvent(e) {
    if (e.id != null) this.lastId = e.id;
    this.events++;
    switch (e.event) {
      case 'progress':
        this.onProgress(e.data);
        break;
      case 'snapshot':
        this.onSnapshot(JSON.parse(e.data));
        break;
      case 'load': {
        const d = JSON.parse(e.data);
        this.series.setLoad(d.load_version, d.generation, d.load);
        if (d.optimum) this.series.setOptimum(d.load_version, optimumFromAnswer(d.optimum, this.series.objective));
        if (this.view) {
          this.view.load = d.load;
          this.view.load_version = Math.max(this.view.load_version || 0, d.load_version);
        }
        this.setState('running');
        this.onChange({ series: true, view: true });
        this.refresh();
        break;
      }
      case 'converged': {
        const d = JSON.parse(e.data);
        this.keepSolution(d.load_version, d.solution);
        if (this.view && this.view.online) this.setState('converged');
        this.onChange({ series: true, view: true });
        this.refresh();
        break;
      }
      case 'done': {
        const d = JSON.parse(e.data);
        this.setState(d.state);
        if (d.solution) this.final = d.solution;
        if (d.solution) this.keepSolution(this.view ? this.view.load_version : 0, d.solution);
        this.streamDone = true;
        this.onChange({ series: true, view: true });
        this.refresh();
        break;
      }
      case 'lagged': {
        const d = JSON.parse(e.data);
        this.lagged += d.skipped || 0;
        break;
      }
      case 'shutdown': {
        const d = JSON.parse(e.data);
        if (d.resumes) {
          // A server with --data-dir restarting: the job goes on when it is back, and
          // the loop reconnects with Last-Event-ID (no gap, no duplicate).
          this.restarting = true;
          const after = this.lastId != null ? `, to resume after event ${this.lastId}` : '';
          if (this.main) {
            this.onError(new ApiError({
              status: 503,
              detail: `The server is restarting; this job goes on when it is back. Reconnecting by itself${after}.`,
            }));
          }
        } else if (this.main) {
          this.onError(new ApiError({ status: 503, detail: `The server is shutting down: ${d.detail}` }));
        }
        break;
      }
      default:
        break;
    }
  }

  onProgress(data) {
    const gen = intAfter(data, '"generation":');
    if (gen == null || gen <= this.lastGen) return;
    this.lastGen = gen;
    const lv = intAfter(data, '"load_version":') || 0;
    const s = this.series;
    if (s.length === 0 || lv !== s.lastLoadVersion() || gen % s.stride === 0) {
      const rec = JSON.parse(data);
      s.addProgress(rec);
      this.lastProgress = rec;
      this.latestRaw = null;
    } else {
      this.latestRaw = data;
    }
    // A record newer than the job's view means it runs (again: a parked job took a new
    // load). Records the server sent before the view it answered are not news, and a
    // finished job does not run again.
    const seen = this.view && typeof this.view.generation === 'number' ? this.view.generation : -1;
    if (gen > seen && !FINISHED.has(this.state) && this.state !== 'running' && this.state !== 'cancelling') this.setState('running');
  }

  /** Once per frame: the newest record, parsed. */
  flush() {
    if (this.latestRaw) {
      const rec = JSON.parse(this.latestRaw);
      this.latestRaw = null;
      this.series.addProgress(rec);
      this.lastProgress = rec;
    }
  }

  /** Thins the stream (`?every=`) to about EVENTS_PER_SECOND events a second. */
  retune() {
    if (this.fixedEvery) return;
    const now = performance.now();
    const w = this.rateWindow;
    const dt = (now - w.t) / 1000;
    if (dt < 1) return;
    const gens = w.gen >= 0 && this.lastGen > w.gen ? this.lastGen - w.gen : 0;
    this.rateWindow = { t: now, gen: this.lastGen };
    if (w.gen < 0 || now - this.lastRetune < 2000) return;
    const rate = gens / dt;
    if (rate <= 0) return;
    const want = pow2AtLeast(rate / EVENTS_PER_SECOND);
    if (want >= 2 * this.every || want * 4 <= this.every) {
      this.every = want;
      this.lastRetune = now;
      if (this.conn) this.conn.abort();
    }
  }

  onSnapshot(snap) {
    const { history, ...view } = snap;
    this.stateSeq++;
    this.applyView(view);
    this.series.fromHistory(history);
    for (const [v, sol] of this.solutions) this.optimumFromSolution(v, sol);
    this.lastGen = Math.max(this.lastGen, this.series.lastGeneration());
    this.latestRaw = null;
    if (view.progress) this.lastProgress = { ...view.progress, load_version: view.load_version };
    // A job already running fast: thin its stream at once, before the first second of
    // events at full rate (the snapshot's last record gives the job's pace).
    const p = view.progress;
    if (!this.fixedEvery && LIVE.has(view.state) && p && p.elapsed_ms > 200 && p.generation > 0) {
      const want = pow2AtLeast(p.generation / (p.elapsed_ms / 1000) / EVENTS_PER_SECOND);
      if (want >= 2 * this.every) {
        this.every = want;
        this.lastRetune = performance.now();
        if (this.conn) this.conn.abort();
      }
    }
    this.onChange({ series: true, view: true, problem: true });
  }

  // ------------------------------------------------------------ state from GET

  setState(s) {
    if (this.state !== s) {
      this.state = s;
      this.stateSeq++;
    }
  }

  async refresh() {
    if (this.stopped) return;
    if (this.refreshing) {
      this.refreshAgain = true;
      return;
    }
    this.refreshing = true;
    const seq = this.stateSeq;
    try {
      const job = await api.job(this.id);
      if (this.stopped) return;
      // An event that changed the state after this GET was sent is newer than its answer.
      if (seq !== this.stateSeq && !FINISHED.has(job.state)) job.state = this.state;
      this.applyView(job);
      this.onChange({ view: true, series: true });
      await this.fetchOptimum();
    } catch (err) {
      if (!this.stopped && err instanceof ApiError && (err.status === 401 || err.status === 404)) {
        this.stop();
        this.onError(err);
      }
    } finally {
      this.refreshing = false;
      if (this.refreshAgain && !this.stopped) {
        this.refreshAgain = false;
        this.refresh();
      }
    }
  }

  applyView(view) {
    const hadProblem = !!this.problem;
    this.view = view;
    this.state = view.state;
    if (view.problem) this.problem = view.problem;
    const objective = this.objectiveOf(view);
    if (objective && objective !== this.series.objective) {
      this.series.objective = objective;
      this.historyFetchedAt = 0;
      for (const load of this.series.loads.values()) load.optimum = null;
    }
    if (view.solution) {
      if (!LIVE.has(view.state) && view.state !== 'converged') this.final = view.solution;
      this.keepSolution(view.load_version, view.solution);
    }
    const label = this.label();
    if (label !== this.currentLabel) {
      this.currentLabel = label;
      this.onChange({ label: true });
    }
    if (!hadProblem && this.problem) this.onChange({ problem: true, view: true });
  }

  objectiveOf(view) {
    const sol = view.solution || this.final || [...this.solutions.values()].pop();
    if (view.solver && view.solver.objective) return view.solver.objective === 'normal' ? 'normal_norm' : 'norm';
    if (sol && sol.optimum && sol.optimum.of) return sol.optimum.of;
    if (sol && sol.objective) return sol.objective === 'normal' ? 'normal_norm' : 'norm';
    return null;
  }

  keepSolution(version, solution) {
    if (!solution) return;
    this.solutions.set(version, solution);
    while (this.solutions.size > 4) this.solutions.delete(this.solutions.keys().next().value);
    this.optimumFromSolution(version, solution);
    const label = this.label();
    if (label !== this.currentLabel) {
      this.currentLabel = label;
      this.onChange({ label: true });
    }
  }

  optimumFromSolution(version, solution) {
    if (solution && solution.optimum && typeof solution.optimum.norm === 'number' && !this.series.optimum(version)) {
      this.series.setOptimum(version, { value: solution.optimum.norm, status: 'optimal' });
    }
  }

  /** The certified optimum of the current load, from the history, while it is unknown here. */
  async fetchOptimum() {
    const lv = this.loadVersion();
    if (this.series.optimum(lv) || this.state === 'queued') return;
    const now = performance.now();
    if (now - this.historyFetchedAt < 1000) return;
    this.historyFetchedAt = now;
    const history = await api.history(this.id);
    if (this.stopped || !history || !Array.isArray(history.loads)) return;
    for (const load of history.loads) {
      if (load.optimum && !this.series.optimum(load.load_version)) {
        this.series.setOptimum(load.load_version, optimumFromAnswer(load.optimum, this.series.objective));
      }
      const known = this.series.loads.get(load.load_version);
      if (!known || known.fromGeneration == null) {
        this.series.setLoad(load.load_version, load.from_generation, load.load);
        if (load.optimum) this.series.setOptimum(load.load_version, optimumFromAnswer(load.optimum, this.series.objective));
      }
    }
    this.onChange({ series: true });
  }

  /** A PUT's answer: the new load's version and its certified optimum, shown at once. */
  loadAccepted(answer, load) {
    const v = answer.load_version;
    this.putVersion = Math.max(this.putVersion == null ? 0 : this.putVersion, v);
    const known = this.series.loads.get(v);
    if (!known) this.series.setLoad(v, null, load);
    this.series.setOptimum(v, optimumFromAnswer(answer.optimum, this.series.objective));
    this.onChange({ series: true });
  }

  // ------------------------------------------------------------ what the page shows

  loadVersion() {
    const v = this.view;
    let lv = v && typeof v.load_version === 'number' ? v.load_version : 0;
    if (this.lastProgress && this.lastProgress.load_version > lv) lv = this.lastProgress.load_version;
    if (this.putVersion != null && this.putVersion > lv) lv = this.putVersion;
    return lv;
  }

  loadKey() {
    return `${this.id}:${this.view ? this.view.load_version : ''}`;
  }

  objectiveValue(rec) {
    if (!rec) return null;
    return this.series.objective === 'normal_norm' ? rec.normal : rec.norm;
  }

  display() {
    const v = this.view || {};
    const p = this.lastProgress;
    const lv = this.loadVersion();
    let generation = typeof v.generation === 'number' ? v.generation : null;
    if (p && (generation == null || p.generation > generation)) generation = p.generation;
    const best = v.best || null;
    let bestNorm = best ? best.norm : null;
    let bestObjective = best ? { norm: best.norm, normal: best.normal_norm } : null;
    let bestVersion = best ? best.load_version : null;
    let bestFeasible = best ? best.feasible : null;
    if (p && this.state === 'running' && (!best || p.generation > best.generation)) {
      bestNorm = p.best_norm;
      bestObjective = { norm: p.best_norm, normal: p.best_normal_norm };
      bestVersion = p.load_version || 0;
      bestFeasible = feasibleViolation(p.violation);
    }
    const optimum = this.series.optimum(lv);
    let gap = null;
    const y = this.objectiveValue(bestObjective);
    // A gap only for feasible forces: an infeasible string's norm may lie below the optimum.
    if (optimum && optimum.value && typeof y === 'number' && bestVersion === lv && bestFeasible !== false) gap = (y - optimum.value) / optimum.value;
    return {
      state: this.state,
      generation,
      bestNorm,
      bestFeasible: bestVersion === lv ? bestFeasible : null,
      bestViolation: p && p.generation >= (best ? best.generation : 0) ? p.violation : null,
      optimum,
      gap,
      infeasibleLoad: this.infeasibleLoad(lv),
      loadVersion: this.view || p ? lv : null,
    };
  }

  /**
   * Whether load `lv` is certified infeasible: its exact answer (a PUT's, the history's,
   * a load event's) or the answer the job converged or ended with says so.
   */
  infeasibleLoad(lv) {
    const optimum = this.series.optimum(lv);
    if (optimum && optimum.status === 'infeasible') return true;
    const sol = this.final || this.solutions.get(lv);
    return !!(sol && sol.status === 'infeasible');
  }

  answer() {
    const v = this.view;
    if (!v) return null;
    const lv = this.loadVersion();
    const sol = this.final || (this.state === 'converged' ? this.solutions.get(lv) : null);
    if (sol) {
      return {
        source: this.final ? 'the final Solution' : `the Solution load v${lv} converged to`,
        solution: sol,
        status: sol.status,
        contacts: sol.contacts,
        norm: sol.norm,
        normalNorm: sol.normal_norm,
        residuals: sol.residuals,
        feasible: sol.feasible,
        closest: sol.closest || null,
        detail: sol.detail || null,
        gap: sol.optimum ? sol.optimum.gap : null,
        generation: sol.generations,
        loadVersion: this.final ? v.load_version : lv,
      };
    }
    if (!v.best) return null;
    const d = this.display();
    return {
      source: 'the best forces so far',
      solution: null,
      status: v.state,
      contacts: v.best.contacts,
      norm: v.best.norm,
      normalNorm: v.best.normal_norm,
      residuals: v.best.residuals,
      feasible: v.best.feasible,
      closest: null,
      detail: null,
      gap: v.best.load_version === lv ? d.gap : null,
      generation: v.best.generation,
      loadVersion: v.best.load_version,
    };
  }

  label() {
    const sol = this.final || [...(this.solutions ? this.solutions.values() : [])].pop();
    const encoding =
      (this.known && this.known.encoding) || (this.view && this.view.solver && this.view.solver.encoding) || (sol && sol.encoding) || null;
    const short = this.id.length > 6 ? this.id.slice(-6) : this.id;
    return encoding ? `${encoding} ${short}` : `job ${short}`;
  }
}
