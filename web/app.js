// The viewer page: pick or paste a problem, start an EP job (or an exact solve), and
// watch it converge: the chart, the grasp in 3D, the live load, the answer. A job's
// page has its own address (/jobs/{id}), so a link to a running job can be shared.
// Everything the page shows comes from the API (api/openapi.yaml); this file wires the
// panels together, job.js follows one job's event stream.

import { api, ApiError, setToken, getToken, jsonErrorMessage } from './api.js';
import { ConvergenceChart } from './chart.js';
import { GraspView, violations } from './grasp3d.js';
import { fmtGap, fmtInt, fmtNorm, fmtShort } from './format.js';
import { JobWatcher } from './job.js';
import { FEASIBILITY_TOLERANCE, optimumFromAnswer } from './series.js';

const $ = (id) => document.getElementById(id);

const el = {
  connection: $('connection'),
  tokenPanel: $('token-panel'),
  tokenForm: $('token-form'),
  tokenInput: $('token-input'),
  exampleSelect: $('example-select'),
  editor: $('problem-editor'),
  file: $('problem-file'),
  error: $('error'),
  method: $('method'),
  encoding: $('encoding'),
  objective: $('objective'),
  seed: $('seed'),
  maxGenerations: $('max-generations'),
  timeLimit: $('time-limit'),
  online: $('online'),
  start: $('start-job'),
  compare: $('compare-encodings'),
  jobsList: $('jobs-list'),
  jobsEmpty: $('jobs-empty'),
  jobId: $('job-id'),
  jobState: $('job-state'),
  generation: $('generation'),
  bestNorm: $('best-norm'),
  bestNote: $('best-note'),
  stateDetail: $('state-detail'),
  optimumNorm: $('optimum-norm'),
  optimumOf: $('optimum-of'),
  gap: $('gap'),
  loadVersion: $('load-version'),
  cancel: $('cancel-job'),
  jobLink: $('job-link'),
  logNorm: $('log-norm'),
  logGenerations: $('log-generations'),
  showGap: $('show-gap'),
  showPopulation: $('show-population'),
  showViolation: $('show-violation'),
  chart: $('convergence-chart'),
  record: $('chart-record'),
  grasp: $('grasp-view'),
  graspDescription: $('grasp-description'),
  loadHint: $('load-hint'),
  applyLoad: $('apply-load'),
  loadResult: $('load-result'),
  answerSummary: $('answer-summary'),
  answerBody: document.querySelector('#answer-table tbody'),
  answerResiduals: $('answer-residuals'),
  answerNorm: $('answer-norm'),
  answerNormalNorm: $('answer-normal-norm'),
  answerFeasible: $('answer-feasible'),
  answerEquilibrium: $('answer-equilibrium'),
  answerFriction: $('answer-friction'),
  answerTorque: $('answer-torque'),
  answerForceLimit: $('answer-force-limit'),
  answerForceLimitRow: $('answer-force-limit-row'),
  answerGap: $('answer-gap'),
  answerBoundRow: $('answer-bound-row'),
  answerLowerBound: $('answer-lower-bound'),
  answerDetailRow: $('answer-detail-row'),
  answerDetail: $('answer-detail'),
  qualityCompute: $('quality-compute'),
  qualityStatus: $('quality-status'),
  qualityFigures: $('quality-figures'),
  qualityClosure: $('quality-closure'),
  qualityEpsilonL1: $('quality-epsilon-l1'),
  qualityEpsilonLinf: $('quality-epsilon-linf'),
  download: $('download-solution'),
  comparePanel: $('compare-panel'),
  compareLimits: $('compare-limits'),
  compareChart: $('compare-chart'),
  compareRecord: $('compare-record'),
  compareCaption: $('compare-caption'),
  compareBody: document.querySelector('#compare-table tbody'),
  closeCompare: $('close-compare'),
};

const LOAD_INPUTS = ['force', 'torque', 'point'].map((part) => ['x', 'y', 'z'].map((axis) => $(`load-${part}-${axis}`)));
const FORCE_SLIDERS = ['x', 'y', 'z'].map((axis) => $(`load-force-${axis}-slider`));

const state = {
  examples: [],
  /** The open job's watcher, and the overlaid ones (id -> watcher). */
  main: null,
  overlays: new Map(),
  /** An exact solve's answer shown while no job is open: {problem, solution}. */
  exact: null,
  /** The problem in the editor, when it parses (for the preview). */
  preview: null,
  needToken: false,
  /** What this page knows of jobs it started: id -> {encoding, objective}. */
  started: new Map(),
  loadShownFor: null,
  /** The comparison of the encodings: {watchers: [{encoding, watcher}], limits}, or null. */
  compare: null,
};

const chart = new ConvergenceChart(el.chart, el.record);
// The encodings converge at paces a hundredfold apart: a log axis shows all three.
const compareChart = new ConvergenceChart(el.compareChart, el.compareRecord, { logGenerations: true, gap: false });
const grasp = new GraspView(el.grasp, (text) => {
  el.graspDescription.textContent = text;
});
chart.showRecord(null);

// ---------------------------------------------------------------- errors and the token

function showError(err, context) {
  el.error.textContent = '';
  if (!err) {
    el.editor.removeAttribute('aria-invalid');
    return;
  }
  if (err instanceof ApiError && err.unauthorized) {
    askForToken(err);
  }
  const head = document.createElement('div');
  const status = err instanceof ApiError && err.status ? `${err.status}${err.title ? ` ${err.title}` : ''}: ` : '';
  head.textContent = `${context ? `${context}: ` : ''}${status}${err.detail || err.message || String(err)}`;
  el.error.append(head);
  if (err instanceof ApiError && err.field != null) {
    const field = document.createElement('div');
    field.append('Field: ');
    const code = document.createElement('span');
    code.className = 'field';
    code.textContent = err.field === '' ? '(the body as a whole)' : err.field;
    field.append(code);
    el.error.append(field);
    el.editor.setAttribute('aria-invalid', 'true');
  }
  if (err instanceof ApiError && err.retryAfter) {
    const retry = document.createElement('div');
    retry.textContent = `The server asks to retry after ${err.retryAfter} s.`;
    el.error.append(retry);
  }
}

function clearError() {
  showError(null);
}

function askForToken(err) {
  const first = !state.needToken;
  state.needToken = true;
  el.tokenPanel.hidden = false;
  el.connection.textContent = getToken() ? 'The server refused the token (401).' : 'The server needs a token (401).';
  if (first) el.tokenInput.focus();
  if (first) {
    // The stream watchers stop on a 401; the route reopens them once a token is entered.
    stopWatchers();
    state.main = null;
  }
}

el.tokenForm.addEventListener('submit', (e) => {
  e.preventDefault();
  setToken(el.tokenInput.value.trim());
  el.tokenInput.value = '';
  state.needToken = false;
  el.tokenPanel.hidden = true;
  clearError();
  boot();
});

// ---------------------------------------------------------------- examples and the editor

async function loadExamples() {
  const body = await api.examples();
  state.examples = Array.isArray(body.examples) ? body.examples : [];
  const keep = el.exampleSelect.value;
  el.exampleSelect.length = 1;
  for (const ex of state.examples) {
    const opt = document.createElement('option');
    opt.value = ex.name;
    opt.textContent = `${ex.name} — ${ex.title || ''} (${ex.contacts} contacts)`;
    el.exampleSelect.append(opt);
  }
  if (keep) el.exampleSelect.value = keep;
}

el.exampleSelect.addEventListener('change', () => {
  const ex = state.examples.find((x) => x.name === el.exampleSelect.value);
  if (!ex) return;
  el.editor.value = JSON.stringify(ex.problem, null, 2);
  clearError();
  editorChanged();
});

let editorTimer = null;
el.editor.addEventListener('input', () => {
  clearTimeout(editorTimer);
  editorTimer = setTimeout(() => {
    editorTimer = null;
    editorChanged();
  }, 250);
});

/** Parses the editor: `{problem, request}` or `{error}`. */
function parseEditor() {
  const text = el.editor.value;
  if (!text.trim()) return { error: new Error('The editor is empty: choose an example, or paste a problem or a request.') };
  let parsed;
  try {
    parsed = JSON.parse(text);
  } catch (err) {
    return { error: new Error(jsonErrorMessage(text, err)) };
  }
  if (!parsed || typeof parsed !== 'object' || Array.isArray(parsed)) {
    return { error: new Error('Expected a JSON object: a problem ({"contacts", "load"}) or a request ({"problem", "solver"}).') };
  }
  if (Object.prototype.hasOwnProperty.call(parsed, 'problem')) return { problem: parsed.problem, request: parsed };
  return { problem: parsed, request: null };
}

/** A pasted request sets the solver controls it names; a problem is previewed in 3D. */
function editorChanged() {
  const { problem, request, error } = parseEditor();
  if (error) return;
  el.editor.removeAttribute('aria-invalid');
  if (request && request.solver && typeof request.solver === 'object') {
    const s = request.solver;
    if (s.method === 'exact' || s.method === 'ep') el.method.value = s.method;
    if (['normal', 'null_space', 'dual'].includes(s.encoding)) el.encoding.value = s.encoding;
    if (['total', 'normal'].includes(s.objective)) el.objective.value = s.objective;
    for (const [key, input] of [['seed', el.seed], ['max_generations', el.maxGenerations], ['time_limit_ms', el.timeLimit]]) {
      if (typeof s[key] === 'number') input.value = String(s[key]);
    }
  }
  if (request && typeof request.online === 'boolean') el.online.checked = request.online;
  state.preview = problem && typeof problem === 'object' ? problem : null;
  if (!state.main && !state.exact) grasp.set(state.preview, null);
}

function readFile(file) {
  const reader = new FileReader();
  reader.onload = () => {
    el.editor.value = String(reader.result);
    el.exampleSelect.value = '';
    clearError();
    editorChanged();
  };
  reader.onerror = () => showError(new Error(`Could not read ${file.name}.`));
  reader.readAsText(file);
}

el.file.addEventListener('change', () => {
  if (el.file.files && el.file.files[0]) readFile(el.file.files[0]);
});
el.editor.addEventListener('dragover', (e) => {
  e.preventDefault();
  el.editor.classList.add('dragging');
});
el.editor.addEventListener('dragleave', () => el.editor.classList.remove('dragging'));
el.editor.addEventListener('drop', (e) => {
  e.preventDefault();
  el.editor.classList.remove('dragging');
  const file = e.dataTransfer && e.dataTransfer.files && e.dataTransfer.files[0];
  if (file) readFile(file);
});

// ---------------------------------------------------------------- starting work

const wholeNumber = (input, name) => {
  const v = input.value.trim();
  if (v === '') return undefined;
  const n = Number(v);
  if (!Number.isFinite(n)) throw new Error(`${name}: expected a whole number; got ${JSON.stringify(v)}`);
  return n;
};

/** The request the controls and the editor make: `{request, method}`; throws on bad input. */
function buildRequest(encodingOverride, methodOverride) {
  const { problem, request, error } = parseEditor();
  if (error) throw error;
  const solver = { ...(request && request.solver && typeof request.solver === 'object' ? request.solver : {}) };
  const method = methodOverride || el.method.value;
  solver.method = method;
  const objective = el.objective.value;
  if (objective) solver.objective = objective;
  if (method === 'exact') {
    for (const k of ['encoding', 'seed', 'max_generations', 'max_evaluations', 'time_limit_ms', 'population', 'max_population', 'mutation_scale', 'fitness_window', 'step_size', 'weights']) delete solver[k];
    return { method, request: { problem, solver } };
  }
  const encoding = encodingOverride || el.encoding.value;
  if (encoding) solver.encoding = encoding;
  else if (!encodingOverride && request && request.solver && request.solver.encoding == null) delete solver.encoding;
  const seed = wholeNumber(el.seed, 'seed');
  if (seed !== undefined) solver.seed = seed;
  const maxGenerations = wholeNumber(el.maxGenerations, 'max generations');
  if (maxGenerations !== undefined) solver.max_generations = maxGenerations;
  const timeLimit = wholeNumber(el.timeLimit, 'time limit');
  if (timeLimit !== undefined) solver.time_limit_ms = timeLimit;
  return { method, request: { problem, solver, online: el.online.checked } };
}

function objectiveOfRequest(request) {
  return request.solver && request.solver.objective === 'normal' ? 'normal_norm' : 'norm';
}

function defaultEncoding(request) {
  if (request.solver && request.solver.encoding) return request.solver.encoding;
  return request.solver && request.solver.objective === 'normal' ? 'null_space' : 'dual';
}

async function startJob(request) {
  const job = await api.startJob(request);
  state.started.set(job.id, { encoding: defaultEncoding(request), objective: objectiveOfRequest(request), problem: request.problem });
  return job;
}

/** The editor's pending change, applied now (before a start reads the controls). */
function flushEditor() {
  if (editorTimer) {
    clearTimeout(editorTimer);
    editorTimer = null;
    editorChanged();
  }
}

el.start.addEventListener('click', async () => {
  flushEditor();
  clearError();
  let built;
  try {
    built = buildRequest();
  } catch (err) {
    showError(err);
    return;
  }
  el.start.disabled = true;
  try {
    if (built.method === 'exact') {
      const solution = await api.solve(built.request);
      openExact(built.request, solution);
    } else {
      const job = await startJob(built.request);
      navigate(`/jobs/${job.id}`);
    }
    refreshJobs();
  } catch (err) {
    showError(err, built.method === 'exact' ? 'The solve was refused' : 'The job was refused');
  } finally {
    el.start.disabled = false;
  }
});

// The comparison runs each encoding in a job of its own, bounded and not online, so
// that all three end by themselves (the paper's encoding may never find a feasible
// string on a large grasp): at most COMPARE_MAX_GENERATIONS generations and
// COMPARE_TIME_LIMIT_MS each, fewer when the controls ask for fewer. The jobs are
// drawn in their own panel; the open job, its chart and its address are left alone.
export const COMPARE_MAX_GENERATIONS = 20000;
export const COMPARE_TIME_LIMIT_MS = 20000;
const ENCODINGS = ['normal', 'null_space', 'dual'];

el.compare.addEventListener('click', async () => {
  flushEditor();
  clearError();
  const requests = [];
  try {
    for (const encoding of ENCODINGS) {
      const { request } = buildRequest(encoding, 'ep');
      const s = request.solver;
      s.max_generations = Math.min(s.max_generations || COMPARE_MAX_GENERATIONS, COMPARE_MAX_GENERATIONS);
      s.time_limit_ms = Math.min(s.time_limit_ms || COMPARE_TIME_LIMIT_MS, COMPARE_TIME_LIMIT_MS);
      request.online = false;
      requests.push({ encoding, request });
    }
  } catch (err) {
    showError(err, 'The comparison could not start');
    return;
  }
  closeCompare();
  el.compare.disabled = true;
  const runs = [];
  try {
    for (const { encoding, request } of requests) runs.push({ encoding, id: (await startJob(request)).id, request });
  } catch (err) {
    showError(err, 'The comparison could not start');
  } finally {
    el.compare.disabled = false;
  }
  if (!runs.length) return;
  const limits = requests[0].request.solver;
  state.compare = {
    limits: { generations: limits.max_generations, timeMs: limits.time_limit_ms },
    runs: runs.map((run) => ({ ...run, watcher: null, lastState: null })),
  };
  for (const run of state.compare.runs) {
    const w = new JobWatcher(run.id, {
      main: false,
      known: state.started.get(run.id),
      onChange: (what) => compareChanged(run, what),
      onError: (err) => {
        if (err instanceof ApiError && err.unauthorized) askForToken(err);
      },
    });
    run.watcher = w;
    w.start();
  }
  el.comparePanel.hidden = false;
  setText(
    el.compareLimits,
    `Three jobs on this problem, one per encoding, each at most ${fmtInt(limits.max_generations)} generations or ${fmtInt(limits.time_limit_ms / 1000)} s, not online: they end by themselves. The open job is left as it is.`,
  );
  updateCompareChart();
  refreshJobs();
});

function closeCompare() {
  if (!state.compare) return;
  for (const run of state.compare.runs) if (run.watcher) run.watcher.stop();
  state.compare = null;
  el.comparePanel.hidden = true;
  compareChart.setJobs([]);
}

el.closeCompare.addEventListener('click', () => {
  closeCompare();
  renderJobsList();
});

function updateCompareChart() {
  if (!state.compare) return;
  compareChart.setJobs(state.compare.runs.map((run) => ({ id: run.id, label: run.watcher.label(), series: run.watcher.series })));
  compareDirty = true;
  schedule();
}

let compareDirty = false;
function compareChanged(run, what) {
  if (!state.compare || !state.compare.runs.includes(run)) return;
  if (what.series) compareDirty = true;
  if (what.label) updateCompareChart();
  if (run.watcher.state !== run.lastState) {
    // The jobs list shows the server's view: fetch it again when a compared job moves
    // on (a job that converged in a dozen generations was listed as queued).
    run.lastState = run.watcher.state;
    refreshJobs();
  }
  schedule();
}

/** What one compared job shows: from its final Solution once it ended, else its best so far. */
function compareRow(run) {
  const w = run.watcher;
  const d = w.display();
  const sol = w.final;
  const view = w.view || {};
  const best = view.best || null;
  return {
    encoding: run.encoding,
    id: run.id,
    state: w.state || '…',
    ended: ['done', 'cancelled', 'failed'].includes(w.state),
    generation: sol && typeof sol.generations === 'number' ? sol.generations : d.generation,
    norm: sol ? sol.norm : d.bestNorm,
    feasible: sol ? sol.feasible : best ? best.feasible : null,
    status: sol ? sol.status : null,
    gap: sol && sol.optimum && sol.feasible ? sol.optimum.gap : d.gap,
    residuals: sol ? sol.residuals : best ? best.residuals : null,
  };
}

function renderCompare() {
  if (!state.compare) return;
  const rows = state.compare.runs.map(compareRow);
  const trs = new Map([...el.compareBody.children].map((tr) => [tr.dataset.encoding, tr]));
  for (const row of rows) {
    let tr = trs.get(row.encoding);
    if (!tr) {
      tr = document.createElement('tr');
      tr.dataset.encoding = row.encoding;
      for (const k of ['encoding', 'job', 'state', 'generation', 'norm', 'feasible', 'gap']) {
        const td = document.createElement(k === 'encoding' ? 'th' : 'td');
        if (k === 'encoding') td.scope = 'row';
        td.className = k;
        tr.append(td);
      }
      el.compareBody.append(tr);
    }
    tr.dataset.state = row.state;
    tr.dataset.feasible = row.feasible == null ? '' : String(row.feasible);
    const cell = (k) => tr.querySelector(`.${k}`);
    setText(cell('encoding'), row.encoding);
    if (!cell('job').firstChild) {
      const a = document.createElement('a');
      a.href = `/jobs/${row.id}`;
      a.textContent = row.id.length > 6 ? row.id.slice(-6) : row.id;
      a.title = `open job ${row.id}`;
      cell('job').append(a);
    }
    setText(cell('state'), row.status ? `${row.state} (${row.status})` : row.state);
    setText(cell('generation'), fmtInt(row.generation));
    setText(cell('norm'), fmtShort(row.norm, 8));
    setText(cell('feasible'), row.feasible == null ? '—' : row.feasible ? 'yes' : 'no');
    cell('feasible').className = `feasible${row.feasible === true ? ' good' : row.feasible === false ? ' bad' : ''}`;
    setText(cell('gap'), row.feasible && row.gap != null ? fmtGap(row.gap) : '—');
  }
  setText(el.compareCaption, compareCaption(rows));
}

/** The comparison's caption: which encodings ended with feasible forces, which did not, which still run. */
function compareCaption(rows) {
  const ended = rows.filter((r) => r.ended);
  const feasible = ended.filter((r) => r.feasible === true).map((r) => r.encoding);
  const notFeasible = ended.filter((r) => r.feasible !== true);
  const running = rows.filter((r) => !r.ended).map((r) => r.encoding);
  const parts = [];
  if (feasible.length) parts.push(`Ended feasible (inside every cone and torque limit, balancing the load): ${feasible.join(', ')}.`);
  for (const r of notFeasible) {
    const res = r.residuals;
    const limit = res && typeof res.force_limit === 'number' ? `, force limit ${fmtShort(res.force_limit, 2)}` : '';
    const why = res ? ` (residuals: equilibrium ${fmtShort(res.equilibrium, 2)}, friction ${fmtShort(res.friction, 2)}, torque ${fmtShort(res.torque, 2)}${limit})` : '';
    parts.push(`Ended not feasible: ${r.encoding} after ${fmtInt(r.generation)} generations, ${r.state === 'done' ? `status ${r.status}` : r.state}; its forces are no valid grasp${why}.`);
  }
  if (running.length) parts.push(`Still running: ${running.join(', ')}.`);
  return parts.join(' ');
}

// ---------------------------------------------------------------- routing

function routeFromLocation() {
  const m = /^\/jobs\/([^/]+)\/?$/.exec(location.pathname);
  const params = new URLSearchParams(location.search);
  const overlays = (params.get('overlay') || '').split(',').filter(Boolean);
  return m ? { job: decodeURIComponent(m[1]), overlays } : { job: null, overlays: [] };
}

function navigate(path) {
  if (location.pathname + location.search !== path) history.pushState(null, '', path);
  applyRoute();
}

window.addEventListener('popstate', applyRoute);

function applyRoute() {
  if (state.needToken) return;
  const route = routeFromLocation();
  if (!route.job) {
    closeJob();
    render();
    return;
  }
  if (!state.main || state.main.id !== route.job) openJob(route.job);
  const want = new Set(route.overlays.filter((id) => id !== route.job));
  for (const [id, w] of state.overlays) {
    if (!want.has(id)) {
      w.stop();
      state.overlays.delete(id);
    }
  }
  for (const id of want) if (!state.overlays.has(id)) state.overlays.set(id, makeWatcher(id, false));
  updateChartJobs();
  renderJobsList();
}

function makeWatcher(id, main) {
  const known = state.started.get(id);
  const every = Number(new URLSearchParams(location.search).get('every'));
  const w = new JobWatcher(id, {
    main,
    known,
    every: Number.isInteger(every) && every > 0 ? every : null,
    onChange: (what) => changed(w, what),
    onError: (err) => {
      if (err instanceof ApiError && err.unauthorized) askForToken(err);
      else if (main) showError(err, `Job ${id}`);
    },
  });
  w.start();
  return w;
}

function openJob(id) {
  closeJob();
  state.exact = null;
  state.loadShownFor = null;
  state.main = makeWatcher(id, true);
  el.jobId.textContent = id;
  el.jobLink.hidden = false;
  el.jobLink.href = `/jobs/${id}`;
  document.title = `grasp-force · job ${id}`;
  updateChartJobs();
}

function closeJob() {
  stopWatchers();
  state.main = null;
  el.jobId.textContent = '';
  el.jobLink.hidden = true;
  document.title = 'grasp-force viewer';
  updateChartJobs();
}

function stopWatchers() {
  if (state.main) state.main.stop();
  for (const w of state.overlays.values()) w.stop();
  state.overlays.clear();
}

function openExact(request, solution) {
  if (location.pathname !== '/') history.pushState(null, '', '/');
  closeJob();
  state.exact = { problem: request.problem, solution, objective: objectiveOfRequest(request) };
  const infeasibleLoad = solution.status === 'infeasible';
  grasp.set(request.problem, (infeasibleLoad && closestOf(solution)) || solution.contacts, request.problem.load, { feasible: solution.feasible, residuals: solution.residuals, infeasibleLoad });
  render();
}

function updateChartJobs() {
  const jobs = [];
  if (state.main) jobs.push(state.main);
  for (const w of state.overlays.values()) jobs.push(w);
  chart.setJobs(jobs.map((w) => ({ id: w.id, label: w.label(), series: w.series })));
  chartDirty = true;
  schedule();
}

// ---------------------------------------------------------------- rendering (once per frame)

// Events only mark what changed; the page draws at most every RENDER_INTERVAL_MS, in an
// animation frame: a job streaming 100,000 generations a second costs ten redraws a
// second, not one per event.
let frame = 0;
let timer = 0;
let chartDirty = true;
let lastRender = -Infinity;
const RENDER_INTERVAL_MS = 100;

function schedule() {
  if (frame || timer) return;
  const wait = lastRender + RENDER_INTERVAL_MS - performance.now();
  if (wait > 0) {
    timer = setTimeout(() => {
      timer = 0;
      frame = requestAnimationFrame(onFrame);
    }, wait);
  } else {
    frame = requestAnimationFrame(onFrame);
  }
}

function onFrame(now) {
  frame = 0;
  lastRender = now;
  for (const w of [state.main, ...state.overlays.values()]) if (w) w.flush();
  if (state.compare) for (const run of state.compare.runs) run.watcher.flush();
  render();
  renderCompare();
  if (chartDirty) {
    chartDirty = false;
    chart.update();
  }
  if (compareDirty && state.compare) {
    compareDirty = false;
    compareChart.update();
  }
}

const watchedStates = new WeakMap();
function changed(w, what) {
  if (what.series) chartDirty = true;
  if (watchedStates.get(w) !== w.state) {
    // The list shows the server's view of the jobs: refresh it when a watched one moves.
    watchedStates.set(w, w.state);
    refreshJobs();
  }
  if (what.label) updateChartJobs();
  if (w === state.main && what.view) {
    const view = w.view;
    if (view && (view.problem || w.problem)) {
      const lv = w.loadVersion();
      const infeasibleLoad = w.infeasibleLoad(lv);
      const closest = infeasibleLoad ? closestOf(w.final || w.solutions.get(lv)) : null;
      const forces = closest || (view.best ? view.best.contacts : null);
      grasp.set(w.problem, forces, view.load, view.best || infeasibleLoad ? { feasible: view.best ? view.best.feasible : null, residuals: view.best ? view.best.residuals : null, infeasibleLoad } : null);
      if (state.loadShownFor !== w.loadKey()) {
        state.loadShownFor = w.loadKey();
        showLoad(view.load);
      }
    }
    if (what.problem && w.problem && !el.editor.value.trim()) {
      el.editor.value = JSON.stringify(w.problem, null, 2);
    }
  }
  schedule();
}

const setText = (node, text) => {
  if (node.textContent !== text) node.textContent = text;
};

function render() {
  const w = state.main;
  if (w) renderJob(w);
  else if (state.exact) renderExact(state.exact);
  else renderNothing();
}

function renderNothing() {
  for (const node of [el.jobState, el.generation, el.bestNorm, el.optimumNorm, el.gap, el.loadVersion]) setText(node, '—');
  setText(el.bestNote, '');
  setText(el.stateDetail, '');
  el.jobState.dataset.state = '';
  el.cancel.disabled = true;
  el.applyLoad.disabled = true;
  setText(el.loadHint, 'Open an online job to change its load.');
  renderAnswer(null);
}

/** An infeasible answer's closest forces (Closest.contacts), or null. */
function closestOf(solution) {
  return solution && solution.closest && Array.isArray(solution.closest.contacts) && solution.closest.contacts.length ? solution.closest.contacts : null;
}

/** What an infeasible load means, in words: the certificate the server checked. */
function infeasibleText(version, solution) {
  const which = version == null ? 'this load' : `load v${version}`;
  const closest = solution && solution.closest;
  const left = closest && typeof closest.residual === 'number' ? ` The closest forces leave ${fmtShort(closest.residual, 4)} (force units) of it unbalanced; their norm is no answer.` : '';
  return `Infeasible: no grasp inside the friction cones and torque limits balances ${which}. A Farkas certificate, checked by the server, proves it: along one wrench direction, every such grasp falls short of what the load needs.${left}`;
}

function renderExact(exact) {
  const s = exact.solution;
  const infeasible = s.status === 'infeasible';
  setText(el.jobState, s.status);
  el.jobState.dataset.state = s.status;
  setText(el.generation, '—');
  setText(el.bestNorm, infeasible ? 'infeasible' : fmtNorm(s.norm));
  setText(el.bestNote, '');
  setText(el.stateDetail, infeasible ? infeasibleText(null, s) : '');
  el.stateDetail.classList.toggle('bad', infeasible);
  setText(el.optimumOf, exact.objective === 'normal_norm' ? '‖r_n‖' : '‖r‖');
  setText(el.optimumNorm, s.status === 'infeasible' ? 'infeasible' : fmtNorm(exact.objective === 'normal_norm' ? s.normal_norm : s.norm));
  setText(el.gap, s.status === 'infeasible' ? '—' : '0 (exact)');
  setText(el.loadVersion, '—');
  el.cancel.disabled = true;
  el.applyLoad.disabled = true;
  setText(el.loadHint, 'An exact solve has no job; start an online EP job to change its load.');
  renderAnswer({
    problem: exact.problem,
    solution: s,
    contacts: infeasible ? closestOf(s) || s.contacts : s.contacts,
    closestShown: infeasible && !!closestOf(s),
    status: s.status,
    source: 'exact solve',
    norm: s.norm,
    normalNorm: s.normal_norm,
    residuals: s.residuals,
    feasible: s.feasible,
    gap: infeasible ? null : 0,
    detail: s.detail || null,
  });
}

function renderJob(w) {
  const d = w.display();
  // A job parked (or ended) on a certified infeasible load has no answer to be green about.
  const infeasible = d.infeasibleLoad && ['converged', 'done'].includes(d.state);
  setText(el.jobState, infeasible ? 'infeasible' : d.state || '…');
  el.jobState.dataset.state = infeasible ? 'infeasible' : d.state || '';
  el.jobState.title = infeasible ? `The job is ${d.state}; its load is infeasible.` : '';
  setText(el.generation, fmtInt(d.generation));
  setText(el.bestNorm, d.infeasibleLoad ? 'infeasible' : fmtNorm(d.bestNorm));
  setText(
    el.bestNote,
    !d.infeasibleLoad && d.bestFeasible === false && d.bestNorm != null
      ? `no feasible string yet: not an answer${typeof d.bestViolation === 'number' ? ` (violation ${fmtShort(d.bestViolation, 2)}, feasible at ${FEASIBILITY_TOLERANCE})` : ''}`
      : '',
  );
  const lv = d.loadVersion;
  setText(el.stateDetail, d.infeasibleLoad ? `${infeasibleText(lv, w.final || w.solutions.get(lv))} The job is ${d.state}${d.state === 'converged' ? ': parked, it takes a new load' : ''}.` : '');
  el.stateDetail.classList.toggle('bad', !!d.infeasibleLoad);
  setText(el.optimumOf, w.series.objective === 'normal_norm' ? '‖r_n‖' : '‖r‖');
  setText(el.optimumNorm, d.optimum ? (d.optimum.value != null ? fmtNorm(d.optimum.value) : d.optimum.status || '—') : '—');
  setText(el.gap, d.gap != null && !d.infeasibleLoad ? fmtGap(d.gap) : '—');
  setText(el.loadVersion, d.loadVersion != null ? String(d.loadVersion) : '—');
  const live = ['queued', 'running', 'converged', 'cancelling'].includes(d.state);
  el.cancel.disabled = !live || d.state === 'cancelling';
  const canLoad = !!(w.view && w.view.online) && ['running', 'converged'].includes(d.state);
  el.applyLoad.disabled = !canLoad || applying;
  setText(
    el.loadHint,
    canLoad ? 'Edit the load and apply it: the EP keeps its population and re-converges.' : w.view && !w.view.online ? 'This job is not online: it takes no new load.' : 'The job takes no new load now.',
  );
  const answer = w.answer();
  renderAnswer(answer ? { ...answer, problem: w.problem } : null);
}

let answerKey = '';
function renderAnswer(a) {
  const key = a ? `${a.source}|${a.status}|${a.norm}|${a.feasible}|${a.generation}|${a.loadVersion}|${a.contacts ? a.contacts.length : 0}|${a.gap}` : '';
  if (key === answerKey) return;
  answerKey = key;
  el.answerBody.textContent = '';
  state.download = a && a.solution ? a.solution : null;
  el.download.disabled = !state.download;
  renderAnswerFigures(a);
  showQualityFor(a && a.problem ? a.problem : null);
  if (!a) {
    el.answerSummary.textContent = 'No answer yet.';
    return;
  }
  let contacts = a.contacts || [];
  let closestShown = !!a.closestShown;
  if (a.status === 'infeasible' && !contacts.length && closestOf(a.solution)) {
    contacts = closestOf(a.solution);
    closestShown = true;
  }
  const parts = [a.source];
  if (a.status) parts.push(`status ${a.status}`);
  if (a.generation != null) parts.push(`generation ${fmtInt(a.generation)}`);
  if (a.loadVersion != null) parts.push(`load v${a.loadVersion}`);
  if (a.status === 'infeasible') parts.push('no grasp balances the load' + (closestShown ? '; the table shows the closest forces, which leave part of it unbalanced' : ''));
  el.answerSummary.textContent = parts.join(', ');
  const excess = a.problem && contacts.length === (a.problem.contacts || []).length ? violations(a.problem, contacts) : [];
  contacts.forEach((c, i) => {
    const tr = document.createElement('tr');
    // Torsion only where the contact is soft (the answer reports it there alone).
    const torsion = typeof c.torsion === 'number' ? fmtShort(c.torsion, 7) : '—';
    const limited = a.problem && a.problem.contacts[i] && (a.problem.contacts[i].max_normal_force != null || a.problem.contacts[i].min_normal_force != null);
    const cells = [
      String(i),
      fmtShort(c.normal_force, 7),
      fmtShort(c.tangential[0], 7),
      fmtShort(c.tangential[1], 7),
      torsion,
      c.force.map((v) => fmtShort(v, 5)).join(', '),
      excess[i] ? fmtShort(excess[i].friction, 3) : '—',
      excess[i] && limited ? fmtShort(excess[i].limit, 3) : '—',
    ];
    cells.forEach((text, k) => {
      const td = document.createElement(k === 0 ? 'th' : 'td');
      if (k === 0) td.scope = 'row';
      td.textContent = text;
      if (k === 6 && excess[i] && excess[i].friction > 1e-9) td.className = 'bad';
      if (k === 7 && excess[i] && excess[i].limit > 1e-9) td.className = 'bad';
      tr.append(td);
    });
    el.answerBody.append(tr);
  });
}

/** The Answer panel's figures: the answer's norms, feasibility and residuals, as the API gave them. */
function renderAnswerFigures(a) {
  const r = a && a.residuals;
  setText(el.answerNorm, fmtNorm(a && a.norm));
  setText(el.answerNormalNorm, fmtNorm(a && a.normalNorm));
  setText(el.answerFeasible, !a || a.feasible == null ? '—' : a.feasible ? 'yes' : 'no');
  el.answerFeasible.dataset.feasible = !a || a.feasible == null ? '' : String(a.feasible);
  setText(el.answerEquilibrium, fmtShort(r && r.equilibrium, 3));
  setText(el.answerFriction, fmtShort(r && r.friction, 3));
  setText(el.answerTorque, fmtShort(r && r.torque, 3));
  // Present only when some contact has a max_normal_force.
  el.answerForceLimitRow.hidden = !(r && typeof r.force_limit === 'number');
  setText(el.answerForceLimit, fmtShort(r && r.force_limit, 3));
  setText(el.answerGap, a && a.gap != null ? (a.gap === 0 && a.source === 'exact solve' ? '0 (exact)' : fmtGap(a.gap)) : '—');
  const s = a && a.solution;
  el.answerBoundRow.hidden = !(s && s.lower_bound != null);
  setText(el.answerLowerBound, s && s.lower_bound != null ? fmtNorm(s.lower_bound) : '—');
  const detail = (a && a.detail) || (s && s.detail) || '';
  el.answerDetailRow.hidden = !detail;
  setText(el.answerDetail, detail);
}

// The quality of the current problem, on request: its force closure and certified
// epsilons (docs/quality.md), from a one-candidate batch. Shown until the problem changes.
let qualityProblem = null;
let qualityKey = '';
function showQualityFor(problem) {
  const key = problem ? JSON.stringify(problem) : '';
  el.qualityCompute.disabled = !problem;
  if (key === qualityKey) return;
  qualityKey = key;
  qualityProblem = problem;
  el.qualityFigures.hidden = true;
  setText(el.qualityStatus, '');
}

/** An epsilon measure in words: its certified value and the bracket it comes from. */
function epsilonText(epsilon) {
  if (!epsilon) return '—';
  if (epsilon.status === 'not_closure') return '0 (not force closure, certified)';
  if (epsilon.status !== 'bracketed') return `not certified (upper ${fmtShort(epsilon.upper, 4)})`;
  return `${fmtShort(epsilon.value, 5)} (in [${fmtShort(epsilon.lower, 6)}, ${fmtShort(epsilon.upper, 6)}], width ${fmtShort(epsilon.width, 2)})`;
}

function closureText(closure) {
  if (!closure) return '—';
  if (closure.holds === true) return `yes (weakest unit wrench needs ‖r‖ ${fmtShort(closure.worst_norm, 4)})`;
  if (closure.holds === false) return `no: certified to fail ${closure.failed.join(', ')}`;
  return 'undecided';
}

el.qualityCompute.addEventListener('click', async () => {
  const problem = qualityProblem;
  if (!problem) return;
  const key = qualityKey;
  el.qualityCompute.disabled = true;
  setText(el.qualityStatus, 'Computing…');
  try {
    const answer = await api.batch({ candidates: [problem], measures: ['force_closure', 'epsilon_l1', 'epsilon_linf'] });
    if (key !== qualityKey) return;
    const result = answer.results[0] || {};
    if (result.error) {
      setText(el.qualityStatus, result.error.detail);
      return;
    }
    const m = result.measures || {};
    setText(el.qualityClosure, closureText(m.force_closure));
    setText(el.qualityEpsilonL1, epsilonText(m.epsilon_l1));
    setText(el.qualityEpsilonLinf, epsilonText(m.epsilon_linf));
    el.qualityFigures.hidden = false;
    setText(el.qualityStatus, '');
  } catch (err) {
    if (key === qualityKey) setText(el.qualityStatus, err instanceof ApiError ? err.message : String(err));
  } finally {
    el.qualityCompute.disabled = !qualityProblem;
  }
});

el.download.addEventListener('click', () => {
  if (!state.download) return;
  const blob = new Blob([JSON.stringify(state.download, null, 2) + '\n'], { type: 'application/json' });
  const url = URL.createObjectURL(blob);
  const a = document.createElement('a');
  a.href = url;
  a.download = state.main ? `solution-${state.main.id}.json` : 'solution.json';
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 10000);
});

el.cancel.addEventListener('click', async () => {
  if (!state.main) return;
  try {
    await api.cancel(state.main.id);
    state.main.refresh();
  } catch (err) {
    showError(err, 'Cancel');
  }
});

for (const [input, key] of [[el.logNorm, 'logNorm'], [el.logGenerations, 'logGenerations'], [el.showGap, 'gap'], [el.showPopulation, 'population'], [el.showViolation, 'violation']]) {
  input.addEventListener('change', () => {
    chart.setOptions({ [key]: input.checked });
    chartDirty = true;
    schedule();
  });
}

// ---------------------------------------------------------------- the live load

function showLoad(load) {
  if (!load) return;
  const parts = [load.force, load.torque || [0, 0, 0], load.point || [0, 0, 0]];
  parts.forEach((v, p) => v.forEach((x, a) => {
    LOAD_INPUTS[p][a].value = String(x);
  }));
  const span = Math.max(10, ...load.force.map((x) => Math.ceil(Math.abs(x) * 2)));
  FORCE_SLIDERS.forEach((s, a) => {
    s.min = String(-span);
    s.max = String(span);
    s.step = String(span / 1000);
    s.value = String(load.force[a]);
  });
}

FORCE_SLIDERS.forEach((slider, a) => {
  slider.addEventListener('input', () => {
    LOAD_INPUTS[0][a].value = slider.value;
  });
  LOAD_INPUTS[0][a].addEventListener('input', () => {
    const v = Number(LOAD_INPUTS[0][a].value);
    if (Number.isFinite(v)) {
      if (Math.abs(v) > Number(slider.max)) {
        slider.max = String(Math.ceil(Math.abs(v) * 2));
        slider.min = String(-Number(slider.max));
      }
      slider.value = String(v);
    }
  });
});

function readLoad() {
  const names = ['force', 'torque', 'point'];
  const load = {};
  LOAD_INPUTS.forEach((inputs, p) => {
    load[names[p]] = inputs.map((input, a) => {
      const text = input.value.trim();
      const v = text === '' ? 0 : Number(text);
      if (!Number.isFinite(v)) throw new Error(`load.${names[p]}[${a}]: expected a number; got ${JSON.stringify(text)}`);
      return v;
    });
  });
  return load;
}

let applying = false;
el.applyLoad.addEventListener('click', async () => {
  const w = state.main;
  if (!w) return;
  clearError();
  let load;
  try {
    load = readLoad();
  } catch (err) {
    showError(err);
    return;
  }
  applying = true;
  el.applyLoad.disabled = true;
  el.loadResult.textContent = 'applying…';
  try {
    const answer = await api.setLoad(w.id, load);
    w.loadAccepted(answer, load);
    const opt = optimumFromAnswer(answer.optimum, w.series.objective);
    el.loadResult.textContent = `load v${answer.load_version} accepted; certified optimum ${opt && opt.value != null ? fmtNorm(opt.value) : answer.optimum.status}`;
  } catch (err) {
    el.loadResult.textContent = 'refused';
    showError(err, 'The load was refused');
  } finally {
    applying = false;
    schedule();
  }
});

// ---------------------------------------------------------------- the jobs list

let jobsTimer = null;
let jobsCache = [];

let jobsInFlight = false;
let jobsAgain = false;

async function refreshJobs() {
  if (jobsInFlight) {
    jobsAgain = true;
    return;
  }
  clearTimeout(jobsTimer);
  if (state.needToken) return;
  jobsInFlight = true;
  try {
    const body = await api.jobs(50);
    jobsCache = Array.isArray(body.jobs) ? body.jobs : [];
    renderJobsList();
  } catch (err) {
    if (err instanceof ApiError && err.unauthorized) {
      jobsInFlight = false;
      askForToken(err);
      return;
    }
  }
  jobsInFlight = false;
  if (jobsAgain) {
    jobsAgain = false;
    refreshJobs();
    return;
  }
  jobsTimer = setTimeout(refreshJobs, document.hidden ? 10000 : 2000);
}

function renderJobsList() {
  const items = new Map([...el.jobsList.children].map((li) => [li.dataset.id, li]));
  const seen = new Set();
  let prev = null;
  for (const job of jobsCache) {
    seen.add(job.id);
    let li = items.get(job.id);
    if (!li) {
      li = document.createElement('li');
      li.dataset.id = job.id;
      const a = document.createElement('a');
      a.href = `/jobs/${job.id}`;
      a.textContent = job.id;
      a.addEventListener('click', (e) => {
        if (e.button !== 0 || e.metaKey || e.ctrlKey || e.shiftKey || e.altKey) return;
        e.preventDefault();
        navigate(`/jobs/${job.id}`);
      });
      const label = document.createElement('label');
      const box = document.createElement('input');
      box.type = 'checkbox';
      box.className = 'overlay';
      box.addEventListener('change', () => toggleOverlay(job.id, box.checked));
      label.append(box, ' overlay');
      const meta = document.createElement('span');
      meta.className = 'meta';
      li.append(a, label, meta);
    }
    const known = state.started.get(job.id);
    const meta = li.querySelector('.meta');
    setText(meta, `${job.state} · generation ${fmtInt(job.generation)} · best ‖r‖ ${job.best_norm == null ? '—' : fmtShort(job.best_norm, 8)} · load v${job.load_version}${job.online ? ' · online' : ''}${known ? ` · ${known.encoding}` : ''} · ${new Date(job.created_unix_ms).toLocaleTimeString()}`);
    const box = li.querySelector('input.overlay');
    const isMain = state.main && state.main.id === job.id;
    box.disabled = !state.main || isMain;
    box.checked = state.overlays.has(job.id);
    box.setAttribute('aria-label', `overlay job ${job.id} on the chart`);
    li.classList.toggle('current', !!isMain);
    if (isMain) li.querySelector('a').setAttribute('aria-current', 'page');
    else li.querySelector('a').removeAttribute('aria-current');
    // Keep the server's order (newest first) without rebuilding the list.
    const want = prev ? prev.nextSibling : el.jobsList.firstChild;
    if (want !== li) el.jobsList.insertBefore(li, want);
    prev = li;
  }
  for (const [id, li] of items) if (!seen.has(id)) li.remove();
  el.jobsEmpty.hidden = jobsCache.length > 0;
}

function toggleOverlay(id, on) {
  const route = routeFromLocation();
  if (!route.job) return;
  const set = new Set(route.overlays);
  if (on) set.add(id);
  else set.delete(id);
  const q = [...set].join(',');
  navigate(`/jobs/${route.job}${q ? `?overlay=${q}` : ''}`);
}

// ---------------------------------------------------------------- start

async function boot() {
  el.connection.textContent = '';
  try {
    await loadExamples();
    el.connection.textContent = 'Connected.';
  } catch (err) {
    if (err instanceof ApiError && err.unauthorized) {
      showError(err, 'The server refused the page');
      return;
    }
    showError(err, 'The examples could not be loaded');
  }
  refreshJobs();
  applyRoute();
}

document.addEventListener('visibilitychange', () => {
  if (!document.hidden) refreshJobs();
});

// For tests and automation: the page's state, read-only.
window.graspForce = {
  get main() {
    return state.main;
  },
  chart,
  compareChart,
  grasp,
  get compare() {
    return state.compare;
  },
};

boot();
