// The viewer page in a real browser (Debian's chromium, driven by playwright-core)
// against a live release binary: scripts/browser.sh starts two servers and sets
//   GF_URL        the server without a token
//   GF_TOKEN_URL  the server started with --token GF_TOKEN
// Every number the page shows is compared with the API's own answer; nothing is
// hard-coded. Screenshots go to target/browser/ (and with UPDATE_SCREENSHOT=1 the
// README's one to docs/viewer.png). Timeouts are generous; nothing is timed.

import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { mkdirSync, copyFileSync } from 'node:fs';
import { dirname, join } from 'node:path';
import { fileURLToPath } from 'node:url';
import { chromium } from 'playwright-core';

const here = dirname(fileURLToPath(import.meta.url));
const repo = join(here, '..', '..');
const shots = process.env.SCREENSHOT_DIR || join(repo, 'target', 'browser');
mkdirSync(shots, { recursive: true });

const BASE = process.env.GF_URL;
const TOKEN_BASE = process.env.GF_TOKEN_URL;
const TOKEN = process.env.GF_TOKEN;
if (!BASE || !TOKEN_BASE || !TOKEN) {
  throw new Error('GF_URL, GF_TOKEN_URL and GF_TOKEN must be set: run scripts/browser.sh BINARY PORT');
}

export const CHROMIUM_ARGS = [
  '--headless',
  '--no-sandbox',
  '--disable-gpu',
  '--disable-background-networking',
  '--disable-component-update',
  '--disable-sync',
  '--no-first-run',
  '--disable-quic',
];

let browser;
const pageErrors = [];

before(async () => {
  // playwright gives each launch a fresh, temporary user-data-dir.
  browser = await chromium.launch({ executablePath: process.env.CHROMIUM || '/usr/bin/chromium', args: CHROMIUM_ARGS });
});

after(async () => {
  if (browser) await browser.close();
});

async function newPage(width = 1400, height = 1000) {
  const context = await browser.newContext({ viewport: { width, height } });
  const page = await context.newPage();
  page.on('pageerror', (e) => pageErrors.push(e.message));
  page.on('console', (m) => {
    if (m.type() === 'error' && !/status of (401|404|422)/.test(m.text())) pageErrors.push(m.text());
  });
  return page;
}

async function apiCall(base, method, path, body, token) {
  const headers = { Accept: 'application/json' };
  if (body !== undefined) headers['Content-Type'] = 'application/json';
  if (token) headers.Authorization = `Bearer ${token}`;
  const r = await fetch(base + path, { method, headers, body: body === undefined ? undefined : JSON.stringify(body) });
  const text = await r.text();
  return { status: r.status, body: text ? JSON.parse(text) : null };
}

/** Polls `probe` until it returns a truthy value; fails with `describe()` of the last state. */
async function waitFor(probe, { timeout = 120_000, interval = 250, describe = () => '' } = {}) {
  const end = Date.now() + timeout;
  let last;
  for (;;) {
    last = await probe();
    if (last) return last;
    if (Date.now() > end) throw new Error(`timed out after ${timeout} ms: ${await describe()}`);
    await new Promise((r) => setTimeout(r, interval));
  }
}

const text = async (page, id) => ((await page.getByTestId(id).textContent()) || '').trim();
const numberIn = async (page, id) => Number((await text(page, id)).replace(/,/g, ''));
const sig7 = (v) => Number(v).toPrecision(7);

async function figures(page) {
  const out = {};
  for (const id of ['job-state', 'generation', 'best-norm', 'optimum-norm', 'gap', 'load-version']) out[id] = await text(page, id);
  return out;
}

/** Pixels of a canvas (or of every canvas under an element) near `rgb`, and all non-background ones. */
async function ink(page, testid, rgb) {
  return page.getByTestId(testid).evaluate((node, rgb) => {
    const canvases = node.tagName === 'CANVAS' ? [node] : [...node.querySelectorAll('canvas')];
    let near = 0;
    let drawn = 0;
    for (const c of canvases) {
      const { data } = c.getContext('2d').getImageData(0, 0, c.width, c.height);
      const bg = [data[0], data[1], data[2], data[3]];
      for (let i = 0; i < data.length; i += 4) {
        if (data[i + 3] > 0 && (data[i] !== bg[0] || data[i + 1] !== bg[1] || data[i + 2] !== bg[2] || data[i + 3] !== bg[3])) drawn++;
        if (data[i + 3] > 200 && Math.abs(data[i] - rgb[0]) + Math.abs(data[i + 1] - rgb[1]) + Math.abs(data[i + 2] - rgb[2]) < 60) near++;
      }
    }
    return { near, drawn, canvases: canvases.length };
  }, rgb);
}

const BLUE = [0x00, 0x72, 0xb2]; // the first job's line, and the contact forces' arrows

/** Waits until the chart's curve reaches `generation` (within 1%: a fast job's stream is thinned). */
async function chartReaches(page, generation) {
  const chart = page.getByTestId('convergence-chart');
  await waitFor(async () => Number(await chart.getAttribute('data-last-generation')) >= Math.floor(0.99 * generation), {
    timeout: 60_000,
    describe: async () => `the chart ends at generation ${await chart.getAttribute('data-last-generation')}, the job is at ${generation}`,
  });
}

/** Waits until the page and the API agree that the job is converged under `loadVersion`, and returns both. */
async function waitConverged(page, base, id, loadVersion, token) {
  let api;
  let shown;
  await waitFor(
    async () => {
      api = (await apiCall(base, 'GET', `/v1/jobs/${id}`, undefined, token)).body;
      shown = await figures(page);
      return (
        api.state === 'converged' &&
        api.load_version === loadVersion &&
        api.best &&
        api.best.load_version === loadVersion &&
        shown['job-state'] === 'converged' &&
        shown['load-version'] === String(loadVersion) &&
        sig7(shown['best-norm']) === sig7(api.best.norm)
      );
    },
    { describe: () => `page ${JSON.stringify(shown)}, API state ${api && api.state} v${api && api.load_version} best ${api && api.best && api.best.norm}` },
  );
  return { api, shown };
}

let jobId;
let jobUrl;
let firstFigures;
let grasp16;

test('the open server: a job from an example, watched to convergence, then a new load', async (t) => {
  const page = await newPage();
  await page.goto(`${BASE}/`);
  await waitFor(async () => (await page.getByTestId('example-select').locator('option[value="grasp-16"]').count()) === 1, { timeout: 60_000 });
  const examples = (await apiCall(BASE, 'GET', '/v1/examples')).body.examples;
  grasp16 = examples.find((e) => e.name === 'grasp-16').problem;

  await page.getByTestId('example-select').selectOption('grasp-16');
  const edited = JSON.parse(await page.getByTestId('problem-editor').inputValue());
  assert.deepEqual(edited, grasp16, 'the editor holds the example the API serves');
  await page.getByLabel('Encoding').selectOption('null_space');
  await page.getByLabel('Seed').fill('1');
  await page.getByLabel(/^Online/).check();
  await page.getByTestId('start-job').click();
  await page.waitForURL(/\/jobs\/[a-z0-9-]+\.[0-9a-f]{16}$/, { timeout: 60_000 });
  jobUrl = page.url();
  jobId = jobUrl.split('/').pop();

  await t.test('converges: best-norm is the API best norm, optimum-norm the exact optimum', async () => {
    const { api, shown } = await waitConverged(page, BASE, jobId, 0);
    const exact = (await apiCall(BASE, 'POST', '/v1/solve', { problem: grasp16, solver: { method: 'exact' } })).body;
    assert.equal(exact.status, 'optimal');
    await waitFor(async () => sig7(await text(page, 'optimum-norm')) === sig7(exact.norm), {
      timeout: 60_000,
      describe: async () => `optimum-norm ${await text(page, 'optimum-norm')} vs exact ${exact.norm}`,
    });
    assert.equal(sig7(shown['best-norm']), sig7(api.best.norm));
    await chartReaches(page, api.generation);
    assert.ok((await text(page, 'best-norm')).replace(/[^0-9]/g, '').replace(/^0+/, '').length >= 7, 'at least 7 significant digits');
    assert.equal(await numberIn(page, 'generation'), api.generation);
    const gap = await numberIn(page, 'gap');
    const expected = (api.best.norm - exact.norm) / exact.norm;
    assert.ok(Math.abs(gap - expected) <= 0.01 * Math.abs(expected) + 1e-15, `gap ${gap} vs ${expected}`);
    assert.ok(gap < 1e-3, `converged far from the optimum: ${gap}`);
  });

  await t.test('the chart and the 3D view have drawn', async () => {
    await waitFor(async () => Number(await page.getByTestId('convergence-chart').getAttribute('data-points')) > 20, { timeout: 60_000 });
    const chart = await waitFor(async () => {
      const c = await ink(page, 'convergence-chart', BLUE);
      return c.near > 150 ? c : null;
    }, { timeout: 60_000, describe: async () => JSON.stringify(await ink(page, 'convergence-chart', BLUE)) });
    assert.ok(chart.canvases >= 1);
    const view = await ink(page, 'grasp-view', BLUE);
    assert.ok(view.drawn > 2000, `grasp view drew ${view.drawn} pixels`);
    assert.ok(view.near > 30, `no force arrows drawn (${view.near} blue pixels)`);
    // Keyboard: the arrow keys orbit the focused 3D view (its picture changes) and move
    // the chart's cursor (its record is read out).
    const snap = () => page.getByTestId('grasp-view').evaluate((c) => c.toDataURL());
    const before = await snap();
    await page.getByTestId('grasp-view').focus();
    for (let i = 0; i < 5; i++) await page.keyboard.press('ArrowLeft');
    await waitFor(async () => (await snap()) !== before, { timeout: 60_000, describe: () => 'the 3D view did not turn' });
    await page.getByTestId('convergence-chart').focus();
    await page.keyboard.press('End');
    await waitFor(async () => /generation [\d,]+ — /.test(await page.locator('#chart-record').textContent()), {
      timeout: 60_000,
      describe: async () => await page.locator('#chart-record').textContent(),
    });
    // The jobs list links the job.
    await waitFor(async () => (await page.getByTestId('jobs-list').locator(`a[href="/jobs/${jobId}"]`).count()) === 1, { timeout: 60_000 });
    await page.screenshot({ path: join(shots, 'converged.png'), fullPage: true });
  });

  await t.test('a new load: load-version 1 and the PUT optimum at once, then re-convergence', async () => {
    const force = [0.5, 2, -12];
    for (const [axis, v] of ['x', 'y', 'z'].map((a, i) => [a, force[i]])) await page.getByTestId(`load-force-${axis}`).fill(String(v));
    const put = page.waitForResponse((r) => r.request().method() === 'PUT' && r.url().endsWith(`/v1/jobs/${jobId}/load`));
    await page.getByTestId('apply-load').click();
    const response = await put;
    assert.equal(response.status(), 200);
    const accepted = await response.json();
    assert.equal(accepted.load_version, 1);
    assert.deepEqual(JSON.parse(response.request().postData()).force, force, 'the page sent the load typed in');
    await waitFor(async () => (await text(page, 'load-version')) === '1' && sig7(await text(page, 'optimum-norm')) === sig7(accepted.optimum.norm), {
      timeout: 60_000,
      describe: async () => JSON.stringify(await figures(page)),
    });
    const { api, shown } = await waitConverged(page, BASE, jobId, 1);
    assert.equal(sig7(shown['optimum-norm']), sig7(accepted.optimum.norm));
    assert.equal(sig7(shown['best-norm']), sig7(api.best.norm));
    assert.deepEqual(api.load.force, force);
    await chartReaches(page, api.generation);
    const gap = await numberIn(page, 'gap');
    assert.ok(gap >= 0 && gap < 1e-3, `re-converged far from the PUT's optimum: gap ${gap}`);
    // The chart marks the change: the load's first generation is on it.
    const marks = await page.evaluate(() => [...window.graspForce.main.series.loads.values()].map((l) => [l.version, l.fromGeneration]));
    assert.ok(marks.some(([v, g]) => v === 1 && g > 0), `load marks ${JSON.stringify(marks)}`);
    firstFigures = await figures(page);
    await page.screenshot({ path: join(shots, 'reloaded.png'), fullPage: true });
    if (process.env.UPDATE_SCREENSHOT === '1') {
      // The README's picture: the top of the page (status, chart, grasp), the stream settled.
      await page.getByTestId('grasp-view').focus();
      await page.keyboard.press('Home');
      await page.getByTestId('grasp-view').blur();
      await page.evaluate(() => window.scrollTo(0, 0));
      await page.waitForTimeout(1000);
      await page.screenshot({ path: join(shots, 'viewer.png'), fullPage: true, clip: { x: 0, y: 0, width: 1400, height: 1300 } });
      copyFileSync(join(shots, 'viewer.png'), join(repo, 'docs', 'viewer.png'));
    }
  });
  await page.context().close();
});

test('a second page on the job URL shows the same state and numbers', async () => {
  assert.ok(jobUrl, 'the first test started a job');
  const page = await newPage();
  await page.goto(jobUrl);
  const { api } = await waitConverged(page, BASE, jobId, 1);
  await waitFor(async () => (await text(page, 'optimum-norm')) === firstFigures['optimum-norm'], { timeout: 60_000, describe: async () => JSON.stringify(await figures(page)) });
  assert.deepEqual(await figures(page), firstFigures);
  assert.equal(await numberIn(page, 'generation'), api.generation);
  await chartReaches(page, api.generation);
  // It drew the whole history, converged before it opened, and the grasp from the job's problem.
  const chart = await waitFor(async () => {
    const c = await ink(page, 'convergence-chart', BLUE);
    return c.near > 150 ? c : null;
  }, { timeout: 60_000 });
  assert.ok(chart.near > 150);
  assert.ok((await ink(page, 'grasp-view', BLUE)).near > 30);
  assert.deepEqual(JSON.parse(await page.getByTestId('problem-editor').inputValue()), grasp16, 'the job page shows its problem');
  await page.screenshot({ path: join(shots, 'second-page.png'), fullPage: true });
  await page.context().close();
});

test('invalid input: the server error names the field; malformed JSON its place', async () => {
  const page = await newPage();
  await page.goto(`${BASE}/`);
  await waitFor(async () => (await page.getByTestId('example-select').locator('option').count()) > 1, { timeout: 60_000 });
  const bad = structuredClone(grasp16);
  bad.contacts[0].normal = [0, 0, 0];
  // What the API itself says (so that the test follows the server's wording).
  const direct = await apiCall(BASE, 'POST', '/v1/jobs', { problem: bad, solver: { method: 'ep' }, online: true });
  assert.equal(direct.status, 422);
  assert.equal(direct.body.field, 'problem.contacts[0].normal');
  const before = (await apiCall(BASE, 'GET', '/v1/jobs')).body.jobs.length;

  await page.getByTestId('problem-editor').fill(JSON.stringify(bad, null, 2));
  await page.getByTestId('start-job').click();
  const error = page.getByTestId('error');
  await waitFor(async () => ((await error.textContent()) || '').includes('problem.contacts[0].normal'), { timeout: 60_000, describe: async () => await error.textContent() });
  assert.ok((await error.textContent()).includes(direct.body.detail), 'the server detail is shown');
  assert.equal(await page.getByTestId('problem-editor').getAttribute('aria-invalid'), 'true');
  assert.equal((await apiCall(BASE, 'GET', '/v1/jobs')).body.jobs.length, before, 'no job was started');
  assert.ok(page.url().endsWith('/'), 'the page stayed');
  await page.screenshot({ path: join(shots, 'invalid.png'), fullPage: true });

  await page.getByTestId('problem-editor').fill('{\n  "contacts": [\n    {"position": [0, 0, 0],,\n');
  await page.getByTestId('start-job').click();
  await waitFor(async () => /malformed at line 3/.test((await error.textContent()) || ''), { timeout: 60_000, describe: async () => await error.textContent() });
  await page.context().close();
});

test('the exact method answers with the certified optimum', async () => {
  const page = await newPage();
  await page.goto(`${BASE}/`);
  await waitFor(async () => (await page.getByTestId('example-select').locator('option[value="paper-ex1-ortho"]').count()) === 1, { timeout: 60_000 });
  await page.getByTestId('example-select').selectOption('paper-ex1-ortho');
  await page.getByLabel('Method').selectOption('exact');
  await page.getByTestId('start-job').click();
  const problem = JSON.parse(await page.getByTestId('problem-editor').inputValue());
  const exact = (await apiCall(BASE, 'POST', '/v1/solve', { problem, solver: { method: 'exact' } })).body;
  await waitFor(async () => (await text(page, 'job-state')) === exact.status, { timeout: 60_000, describe: async () => JSON.stringify(await figures(page)) });
  assert.equal(sig7(await text(page, 'optimum-norm')), sig7(exact.norm));
  assert.equal(await page.getByTestId('answer-table').locator('tbody tr').count(), problem.contacts.length);
  await page.context().close();
});

/** A number as the page's short format shows it with `digits` significant digits (fmtShort). */
const short = (v, digits) => Number(Number(v).toPrecision(digits));
const fmtInt = (v) => Math.round(v).toLocaleString('en-US');

test("an exact solve's Answer: its norms, feasibility and residuals, not dashes", async () => {
  const page = await newPage();
  await page.goto(`${BASE}/`);
  await waitFor(async () => (await page.getByTestId('example-select').locator('option[value="grasp-16"]').count()) === 1, { timeout: 30_000 });
  await page.getByTestId('example-select').selectOption('grasp-16');
  // The stable hook: data-testid method-select, with the option values ep and exact.
  const values = await page.getByTestId('method-select').locator('option').evaluateAll((os) => os.map((o) => o.value));
  assert.deepEqual(values.sort(), ['ep', 'exact']);
  await page.getByTestId('method-select').selectOption('exact');
  await page.getByTestId('start-job').click();
  const problem = JSON.parse(await page.getByTestId('problem-editor').inputValue());
  const exact = (await apiCall(BASE, 'POST', '/v1/solve', { problem, solver: { method: 'exact' } })).body;
  assert.equal(exact.status, 'optimal');
  assert.equal(exact.feasible, true);
  await waitFor(async () => (await text(page, 'answer-norm')) !== '—', { timeout: 30_000, describe: async () => await text(page, 'answer-summary') });
  assert.equal(sig7(await text(page, 'answer-norm')), sig7(exact.norm));
  assert.equal(sig7(await text(page, 'answer-normal-norm')), sig7(exact.normal_norm));
  assert.equal(await text(page, 'answer-feasible'), 'yes');
  for (const r of ['equilibrium', 'friction', 'torque']) {
    const shown = await text(page, `answer-${r}`);
    assert.notEqual(shown, '—', `${r} residual shown`);
    assert.equal(Number(shown), short(exact.residuals[r], 3), `${r} residual ${shown} vs ${exact.residuals[r]}`);
  }
  assert.equal(sig7(await text(page, 'answer-lower-bound')), sig7(exact.lower_bound));
  assert.equal(sig7(await text(page, 'best-norm')), sig7(exact.norm));
  assert.match(await page.locator('#grasp-description').textContent(), /a valid grasp/);
  // A load far larger than the forces: its arrow stays on the canvas.
  await arrowInside(page);
  await page.screenshot({ path: join(shots, 'exact.png'), fullPage: true });
  await page.context().close();
});

/** The 3D view's load arrow (both ends) lies within the canvas. */
async function arrowInside(page) {
  const canvas = page.getByTestId('grasp-view');
  const arrow = JSON.parse(await waitFor(() => canvas.getAttribute('data-load-arrow'), { timeout: 10_000, describe: () => 'no load arrow drawn' }));
  const size = await canvas.evaluate((c) => [c.clientWidth, c.clientHeight]);
  const [x0, y0, x1, y1] = arrow;
  for (const [x, y] of [[x0, y0], [x1, y1]]) {
    assert.ok(x >= 0 && x <= size[0] && y >= 0 && y <= size[1], `load arrow ${JSON.stringify(arrow)} leaves the ${size.join('x')} canvas`);
  }
}

test('an infeasible load: shown infeasible, with what the certificate means; never a green converged', async () => {
  const page = await newPage(1366, 900);
  await page.goto(`${BASE}/`);
  await waitFor(async () => (await page.getByTestId('example-select').locator('option[value="paper-ex1-iso"]').count()) === 1, { timeout: 30_000 });
  await page.getByTestId('example-select').selectOption('paper-ex1-iso');
  await page.getByLabel(/^Online/).check();
  await page.getByTestId('start-job').click();
  await page.waitForURL(/\/jobs\/[a-z0-9-]+\.[0-9a-f]{16}$/, { timeout: 30_000 });
  const id = page.url().split('/').pop();
  await waitConverged(page, BASE, id, 0);

  // Pulling the object up, away from the fingers, is infeasible (the API says so).
  const force = [0, 0, 10];
  const problem = JSON.parse(await page.getByTestId('problem-editor').inputValue());
  const direct = (await apiCall(BASE, 'POST', '/v1/solve', { problem: { ...problem, load: { ...problem.load, force } }, solver: { method: 'exact' } })).body;
  assert.equal(direct.status, 'infeasible', 'the chosen load is infeasible');
  for (const [axis, v] of ['x', 'y', 'z'].map((a, i) => [a, force[i]])) await page.getByTestId(`load-force-${axis}`).fill(String(v));
  const put = page.waitForResponse((r) => r.request().method() === 'PUT' && r.url().endsWith(`/v1/jobs/${id}/load`));
  await page.getByTestId('apply-load').click();
  const accepted = await (await put).json();
  assert.equal(accepted.optimum.status, 'infeasible');

  // The job parks (the server calls it converged); the page says infeasible.
  let api;
  await waitFor(
    async () => {
      api = (await apiCall(BASE, 'GET', `/v1/jobs/${id}`)).body;
      return api.state === 'converged' && api.load_version === 1 && (await text(page, 'job-state')) === 'infeasible';
    },
    { timeout: 60_000, describe: async () => `API ${api && api.state} v${api && api.load_version}, page ${JSON.stringify(await figures(page))}` },
  );
  const shown = await figures(page);
  assert.equal(shown['best-norm'], 'infeasible', "the closest grasp's norm is not shown as the best");
  assert.notEqual(shown['job-state'], 'converged');
  assert.equal(shown['gap'], '—');
  const colour = await page.getByTestId('job-state').evaluate((n) => getComputedStyle(n).color);
  assert.notEqual(colour, 'rgb(0, 110, 79)', 'not green');
  const detail = await text(page, 'state-detail');
  assert.match(detail, /no grasp inside the friction cones and torque limits balances load v1/);
  assert.match(detail, /Farkas certificate/);
  await waitFor(async () => (await text(page, 'answer-feasible')) === 'no', { timeout: 30_000, describe: async () => await text(page, 'answer-summary') });
  assert.match(await text(page, 'answer-summary'), /infeasible/);
  assert.match(await page.locator('#grasp-description').textContent(), /no grasp inside the cones and torque limits balances this load/);
  await arrowInside(page);
  // The load mark's label sits inside the plot, though the change came at its right end.
  const chart = page.getByTestId('convergence-chart');
  const marks = await waitFor(async () => {
    const m = JSON.parse((await chart.getAttribute('data-marks')) || 'null');
    return m && m.labels.some((l) => l.version === 1) ? m : null;
  }, { timeout: 30_000, describe: async () => await chart.getAttribute('data-marks') });
  for (const l of marks.labels) assert.ok(l.left >= marks.plot.left - 0.5 && l.right <= marks.plot.right + 0.5, `label ${JSON.stringify(l)} outside the plot ${JSON.stringify(marks.plot)}`);
  await page.screenshot({ path: join(shots, 'infeasible-load.png'), fullPage: true });

  // A page opened on the job later learns it from the job's history alone.
  const second = await newPage(1366, 900);
  await second.goto(`${BASE}/jobs/${id}`);
  await waitFor(async () => (await text(second, 'job-state')) === 'infeasible' && (await text(second, 'best-norm')) === 'infeasible', {
    timeout: 30_000,
    describe: async () => JSON.stringify(await figures(second)),
  });
  await second.context().close();
  await apiCall(BASE, 'DELETE', `/v1/jobs/${id}`);
  await page.context().close();
});

test('compare the encodings: three bounded jobs in their own panel, the open job untouched, a truthful caption, right states', async () => {
  const page = await newPage(1366, 900);
  await page.goto(`${BASE}/`);
  await waitFor(async () => (await page.getByTestId('example-select').locator('option[value="paper-ex2-iso"]').count()) === 1, { timeout: 30_000 });
  // The open job, which the comparison must leave alone.
  await page.getByTestId('example-select').selectOption('paper-ex2-iso');
  await page.getByLabel(/^Online/).check();
  await page.getByTestId('start-job').click();
  await page.waitForURL(/\/jobs\/[a-z0-9-]+\.[0-9a-f]{16}$/, { timeout: 30_000 });
  const mainUrl = page.url();
  const mainId = mainUrl.split('/').pop();
  await waitConverged(page, BASE, mainId, 0);
  const mainFigures = await figures(page);

  // The big grasp, on which the paper's encoding may run to its limit.
  await page.getByTestId('example-select').selectOption('grasp-16');
  const before = new Set((await apiCall(BASE, 'GET', '/v1/jobs')).body.jobs.map((j) => j.id));
  await page.getByTestId('compare-encodings').click();
  const panel = page.getByTestId('compare-panel');
  await panel.waitFor({ state: 'visible', timeout: 30_000 });
  const rows = page.getByTestId('compare-table').locator('tbody tr');
  await waitFor(async () => (await rows.count()) === 3 && (await rows.evaluateAll((trs) => trs.every((tr) => ['done', 'cancelled', 'failed'].includes(tr.dataset.state)))), {
    timeout: 180_000,
    describe: async () => JSON.stringify(await rows.evaluateAll((trs) => trs.map((tr) => [tr.dataset.encoding, tr.dataset.state, tr.textContent]))),
  });

  // Three new jobs, bounded and not online, one per encoding.
  const started = (await apiCall(BASE, 'GET', '/v1/jobs')).body.jobs.filter((j) => !before.has(j.id));
  assert.equal(started.length, 3, 'three jobs started');
  const views = {};
  for (const j of started) {
    const v = (await apiCall(BASE, 'GET', `/v1/jobs/${j.id}`)).body;
    views[v.solver.encoding] = v;
    assert.equal(v.online, false, `${v.solver.encoding} is not online`);
    assert.ok(v.solver.max_generations <= 20000, `${v.solver.encoding} bounded: max_generations ${v.solver.max_generations}`);
    assert.ok(v.generation <= v.solver.max_generations);
    assert.equal(v.state, 'done', `${v.solver.encoding} ended by itself`);
  }
  assert.deepEqual(Object.keys(views).sort(), ['dual', 'normal', 'null_space']);

  // The open job is untouched: same address, same job, same figures, not cancelled.
  assert.equal(page.url(), mainUrl);
  assert.equal((await page.locator('#job-id').textContent()).trim(), mainId);
  assert.deepEqual(await figures(page), mainFigures);
  assert.equal((await apiCall(BASE, 'GET', `/v1/jobs/${mainId}`)).body.state, 'converged');

  // Each row and the caption say what the API says.
  const caption = await text(page, 'compare-caption');
  for (const [encoding, v] of Object.entries(views)) {
    const row = rows.and(page.locator(`[data-encoding="${encoding}"]`));
    assert.equal(await row.getAttribute('data-feasible'), String(v.solution.feasible), `${encoding} feasible`);
    assert.equal((await row.locator('.feasible').textContent()).trim(), v.solution.feasible ? 'yes' : 'no');
    assert.equal((await row.locator('.generation').textContent()).trim(), fmtInt(v.solution.generations));
    if (v.solution.feasible) assert.match(caption, new RegExp(`Ended feasible[^.]*: [^.]*\\b${encoding}\\b`), caption);
    else assert.match(caption, new RegExp(`Ended not feasible: ${encoding} `), caption);
  }
  assert.doesNotMatch(caption, /all inside/);

  // The lines are best-so-far (never rising), and never below the certified optimum.
  const lines = await page.evaluate(() => {
    const c = window.graspForce.compareChart;
    const data = c.plot.data;
    return c.roles.map((role, i) => ({ ...role, values: data[i + 1].filter((v) => v != null) }));
  });
  const exact = (await apiCall(BASE, 'POST', '/v1/solve', { problem: views.dual.problem, solver: { method: 'exact' } })).body;
  for (const line of lines.filter((l) => l.kind === 'norm')) {
    for (let i = 1; i < line.values.length; i++) assert.ok(line.values[i] <= line.values[i - 1], `job ${line.job}'s line rises at ${i}`);
    for (const v of line.values) assert.ok(v >= exact.norm * (1 - 1e-7), `job ${line.job}'s line at ${v}, below the optimum ${exact.norm}`);
  }

  // The jobs list shows each compared job's state and generation as the API does.
  for (const v of Object.values(views)) {
    const meta = page.getByTestId('jobs-list').locator(`li[data-id="${v.id}"] .meta`);
    await waitFor(async () => ((await meta.textContent()) || '').startsWith(`${v.state} · generation ${fmtInt(v.generation)} `), {
      timeout: 30_000,
      describe: async () => `${await meta.textContent()} vs ${v.state} ${v.generation}`,
    });
  }
  await panel.screenshot({ path: join(shots, 'compare.png') });
  await page.screenshot({ path: join(shots, 'compare-page.png'), fullPage: true });
  for (const v of Object.values(views)) await apiCall(BASE, 'DELETE', `/v1/jobs/${v.id}`);
  await apiCall(BASE, 'DELETE', `/v1/jobs/${mainId}`);
  await page.context().close();
});

test('layout at 1366 px and at 420 px: checkboxes by their labels, axes apart, the load arrow on the canvas', async () => {
  for (const width of [1366, 420]) {
    const page = await newPage(width, 900);
    await page.goto(`${BASE}/`);
    await waitFor(async () => (await page.getByTestId('example-select').locator('option[value="grasp-16"]').count()) === 1, { timeout: 30_000 });
    await page.getByTestId('example-select').selectOption('grasp-16');
    await page.getByLabel('Encoding').selectOption('null_space');
    await page.getByLabel(/^Online/).check();
    await page.getByTestId('start-job').click();
    await page.waitForURL(/\/jobs\/[a-z0-9-]+\.[0-9a-f]{16}$/, { timeout: 30_000 });
    const id = page.url().split('/').pop();
    await waitConverged(page, BASE, id, 0);
    for (const toggle of ['log-generations', 'show-violation', 'show-population']) await page.locator(`#${toggle}`).check();

    // Every chart toggle's checkbox sits on its label's line, just left of it.
    for (const toggle of ['log-norm', 'log-generations', 'show-gap', 'show-population', 'show-violation']) {
      const box = await page.locator(`#${toggle}`).boundingBox();
      const label = await page.locator(`label[for="${toggle}"]`).boundingBox();
      const mid = (b) => b.y + b.height / 2;
      assert.ok(Math.abs(mid(box) - mid(label)) < 4, `${width}px: ${toggle}'s checkbox (${JSON.stringify(box)}) is not on its label's line (${JSON.stringify(label)})`);
      assert.ok(label.x >= box.x + box.width - 1 && label.x - (box.x + box.width) < 12, `${width}px: ${toggle}'s label is not next to its checkbox`);
    }

    // The log axes' ticks lie inside their scales, the lowest above the plot's bottom;
    // the generation labels are short.
    // The plot keeps most of the chart's width, however many axes are asked for.
    const widths = await page.evaluate(() => {
      const u = window.graspForce.chart.plot;
      return { plot: u.bbox.width / (window.devicePixelRatio || 1), chart: window.graspForce.chart.container.clientWidth };
    });
    assert.ok(widths.plot >= 0.45 * widths.chart, `${width}px: the plot is ${widths.plot} px of the chart's ${widths.chart}`);
    const axes = await waitFor(async () => page.evaluate(() => {
      const u = window.graspForce.chart.plot;
      if (!u || !u.axes.some((a) => a.scale === 'viol')) return null;
      const h = u.bbox.height / (window.devicePixelRatio || 1);
      return u.axes.map((a) => ({
        scale: a.scale,
        min: u.scales[a.scale].min,
        max: u.scales[a.scale].max,
        splits: (a._splits || []).filter((v) => v != null),
        positions: (a._splits || []).filter((v) => v != null).map((v) => u.valToPos(v, a.scale)),
        values: (a._values || []).filter((v) => v != null && v !== ''),
        shown: a.show !== false,
        height: h,
      }));
    }), { timeout: 30_000 });
    for (const a of axes.filter((x) => (x.scale === 'gap' || x.scale === 'viol') && x.shown)) {
      assert.ok(a.splits.length > 0, `${width}px: ${a.scale} has ticks`);
      for (const [k, v] of a.splits.entries()) {
        assert.ok(v >= a.min * (1 - 1e-9) && v <= a.max * (1 + 1e-9), `${width}px: ${a.scale} tick ${v} outside [${a.min}, ${a.max}]`);
        assert.ok(a.positions[k] <= a.height - 6 && a.positions[k] >= 0, `${width}px: ${a.scale} tick ${v} at ${a.positions[k]} of ${a.height}`);
      }
    }
    for (const v of axes.find((x) => x.scale === 'x').values) assert.ok(String(v).length <= 5, `${width}px: generation label ${v}`);
    await arrowInside(page);
    await page.getByTestId('convergence-chart').locator('xpath=ancestor::section[1]').screenshot({ path: join(shots, `chart-${width}.png`) });
    await page.getByTestId('grasp-view').locator('xpath=ancestor::section[1]').screenshot({ path: join(shots, `grasp-${width}.png`) });
    await page.screenshot({ path: join(shots, `layout-${width}.png`), fullPage: true });
    await apiCall(BASE, 'DELETE', `/v1/jobs/${id}`);
    await page.context().close();
  }
});

test('with --token: refused without it, works once it is entered', async () => {
  const noToken = await apiCall(TOKEN_BASE, 'GET', '/v1/examples');
  assert.equal(noToken.status, 401, 'the API itself refuses without the token');
  const page = await newPage();
  await page.goto(`${TOKEN_BASE}/`);
  const prompt = page.getByTestId('token-input');
  await prompt.waitFor({ state: 'visible', timeout: 60_000 });
  await waitFor(async () => /401/.test((await page.getByTestId('error').textContent()) || ''), { timeout: 60_000 });
  assert.equal(await page.getByTestId('example-select').locator('option').count(), 1, 'no examples without the token');
  await page.screenshot({ path: join(shots, 'token-prompt.png'), fullPage: true });

  // A wrong token is refused too.
  await prompt.fill(`${TOKEN}-wrong`);
  await page.getByTestId('token-submit').click();
  await prompt.waitFor({ state: 'visible', timeout: 60_000 });
  await waitFor(async () => /refused the token/.test((await page.locator('#connection').textContent()) || ''), { timeout: 60_000 });
  assert.equal(await page.getByTestId('example-select').locator('option').count(), 1);

  await prompt.fill(TOKEN);
  await page.getByTestId('token-submit').click();
  await waitFor(async () => (await page.getByTestId('example-select').locator('option[value="paper-ex2-iso"]').count()) === 1, { timeout: 60_000 });
  assert.equal(await prompt.isVisible(), false);
  await page.getByTestId('example-select').selectOption('paper-ex2-iso');
  await page.getByLabel(/^Online/).check();
  await page.getByTestId('start-job').click();
  await page.waitForURL(/\/jobs\/[a-z0-9-]+\.[0-9a-f]{16}$/, { timeout: 60_000 });
  const id = page.url().split('/').pop();
  const { api } = await waitConverged(page, TOKEN_BASE, id, 0, TOKEN);
  const problem = JSON.parse(await page.getByTestId('problem-editor').inputValue());
  const exact = (await apiCall(TOKEN_BASE, 'POST', '/v1/solve', { problem, solver: { method: 'exact' } }, TOKEN)).body;
  await waitFor(async () => sig7(await text(page, 'optimum-norm')) === sig7(exact.norm), { timeout: 60_000 });
  assert.equal(sig7(await text(page, 'best-norm')), sig7(api.best.norm));

  // The token is kept for the tab: a reload needs no prompt.
  await page.reload();
  await waitConverged(page, TOKEN_BASE, id, 0, TOKEN);
  assert.equal(await prompt.isVisible(), false);
  await apiCall(TOKEN_BASE, 'DELETE', `/v1/jobs/${id}`, undefined, TOKEN);
  await page.context().close();
});

const SKY = [0x56, 0xb4, 0xe9]; // a soft finger's torsion arrow

test('the soft pinch: torsion drawn and tabled as the API answers, its force caps, a frictionless palm as its normal line', async () => {
  const page = await newPage(1366, 900);
  await page.goto(`${BASE}/`);
  await waitFor(async () => (await page.getByTestId('example-select').locator('option[value="soft-pinch"]').count()) === 1, { timeout: 60_000 });
  const examples = (await apiCall(BASE, 'GET', '/v1/examples')).body.examples;
  const pinch = examples.find((e) => e.name === 'soft-pinch').problem;
  await page.getByTestId('example-select').selectOption('soft-pinch');
  assert.deepEqual(JSON.parse(await page.getByTestId('problem-editor').inputValue()), pinch, 'the editor holds the example the API serves');

  // The default EP, watched to convergence: its norm is the exact optimum's to 1e-6.
  await page.getByLabel(/^Online/).check();
  await page.getByTestId('start-job').click();
  await page.waitForURL(/\/jobs\/[a-z0-9-]+\.[0-9a-f]{16}$/, { timeout: 60_000 });
  const id = page.url().split('/').pop();
  const { api } = await waitConverged(page, BASE, id, 0);
  const exact = (await apiCall(BASE, 'POST', '/v1/solve', { problem: pinch, solver: { method: 'exact' } })).body;
  assert.equal(exact.status, 'optimal');
  assert.ok(Math.abs(api.best.norm - exact.norm) <= 1e-6 * exact.norm, `EP ${api.best.norm} vs exact ${exact.norm}`);
  await apiCall(BASE, 'DELETE', `/v1/jobs/${id}`);

  // Point contacts cannot hold it (the API proves it with a certificate).
  const point = structuredClone(pinch);
  for (const c of point.contacts) delete c.torsional_friction;
  const refused = (await apiCall(BASE, 'POST', '/v1/solve', { problem: point, solver: { method: 'exact' } })).body;
  assert.equal(refused.status, 'infeasible');
  assert.ok(refused.closest && refused.closest.certificate, 'with its Farkas certificate');

  // The exact answer, shown: a torsion per soft finger in the table, as the API gives it.
  await page.goto(`${BASE}/`);
  await waitFor(async () => (await page.getByTestId('example-select').locator('option[value="soft-pinch"]').count()) === 1, { timeout: 60_000 });
  await page.getByTestId('example-select').selectOption('soft-pinch');
  await page.getByTestId('method-select').selectOption('exact');
  await page.getByTestId('start-job').click();
  await waitFor(async () => (await text(page, 'answer-norm')) !== '—', { timeout: 30_000, describe: async () => await text(page, 'answer-summary') });
  assert.equal(sig7(await text(page, 'answer-norm')), sig7(exact.norm));
  const rows = page.getByTestId('answer-table').locator('tbody tr');
  assert.equal(await rows.count(), 2);
  for (let i = 0; i < 2; i++) {
    const torsion = await rows.nth(i).locator('td').nth(3).textContent();
    assert.equal(Number(torsion), short(exact.contacts[i].torsion, 7), `contact ${i} torsion ${torsion} vs ${exact.contacts[i].torsion}`);
    assert.equal((await rows.nth(i).locator('td').nth(6).textContent()).trim(), short(0, 3).toString(), 'no limit excess');
  }
  assert.equal(typeof exact.residuals.force_limit, 'number', 'a limited grasp reports its force-limit residual');
  assert.equal(Number(await text(page, 'answer-force-limit')), short(exact.residuals.force_limit, 3));
  const view = page.getByTestId('grasp-view');
  await waitFor(async () => (await view.getAttribute('data-torsion')) === '2', { timeout: 30_000, describe: async () => `torsion arrows ${await view.getAttribute('data-torsion')}` });
  assert.equal(await view.getAttribute('data-soft'), '2');
  assert.equal(await view.getAttribute('data-capped'), '2');
  assert.equal(await view.getAttribute('data-frictionless'), '0');
  const sky = await ink(page, 'grasp-view', SKY);
  assert.ok(sky.near > 30, `no torsion arrows drawn (${sky.near} sky-blue pixels)`);
  assert.match(await page.locator('#grasp-description').textContent(), /a valid grasp/);
  await page.screenshot({ path: join(shots, 'soft-pinch.png'), fullPage: true });

  // A frictionless palm under it: drawn as its normal line, no cone, no torsion.
  const palm = structuredClone(pinch);
  palm.contacts.push({ position: [0, 0, -0.02], normal: [0, 0, 1], friction: 0 });
  await page.getByTestId('problem-editor').fill(JSON.stringify(palm, null, 2));
  await page.getByTestId('start-job').click();
  await waitFor(async () => (await page.getByTestId('answer-table').locator('tbody tr').count()) === 3 && (await view.getAttribute('data-frictionless')) === '1', {
    timeout: 30_000,
    describe: async () => `rows ${await page.getByTestId('answer-table').locator('tbody tr').count()}, frictionless ${await view.getAttribute('data-frictionless')}`,
  });
  assert.equal(await view.getAttribute('data-soft'), '2');
  assert.equal((await page.getByTestId('answer-table').locator('tbody tr').nth(2).locator('td').nth(3).textContent()).trim(), '—', 'no torsion at the palm');
  await page.context().close();
});

test('no script errors on any page', () => {
  if (jobId) apiCall(BASE, 'DELETE', `/v1/jobs/${jobId}`).catch(() => {});
  assert.deepEqual(pageErrors, []);
});

