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

async function newPage() {
  const context = await browser.newContext({ viewport: { width: 1400, height: 1000 } });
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

test('no script errors on any page', () => {
  if (jobId) apiCall(BASE, 'DELETE', `/v1/jobs/${jobId}`).catch(() => {});
  assert.deepEqual(pageErrors, []);
});

