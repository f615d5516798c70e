// The viewer page under a fast stream: main-thread busy share, frame times and JS heap
// while an EP job streams about 100,000 generations a second, and the heap after
// 1,000,000 generations. Uses tests/browser's playwright-core and Debian's chromium.
//
//   node benches/viewer/bench.mjs BINARY [PORT] [--generations N] [--every N]
//                                 [--page PATH] [--web-dir DIR] [--eval JS]
//
// (run `npm ci` in tests/browser first; scripts/browser.sh does). It starts
// `BINARY serve` on 127.0.0.1:PORT with --max-generations above N, starts one EP job
// on examples/paper-ex1-iso.json with the paper's `normal` encoding (which does not
// meet its stop criterion on that grasp, so it runs to max_generations at full speed,
// 150,000-200,000 generations a second here), opens the job's page and samples, once
// a second until the job is done: CDP Performance.getMetrics (TaskDuration over wall
// time = the main thread's busy share; ScriptDuration; JSHeapUsedSize), the CPU time
// of the page's renderer process and of all of chromium (/proc), and the frame
// intervals of a requestAnimationFrame loop. Then the heap after a forced GC.
// `--every N` fixes the page's stream thinning (`?every=N` on the page's address)
// instead of its adaptive default; `--page /` opens the front page instead of the
// job's (what the browser costs without watching). Prints one JSON object.

import { spawn } from 'node:child_process';
import { readFileSync, readdirSync } from 'node:fs';
import { createRequire } from 'node:module';
import { dirname, join } from 'node:path';
import { fileURLToPath } from 'node:url';

const here = dirname(fileURLToPath(import.meta.url));
const repo = join(here, '..', '..');
const require = createRequire(join(repo, 'tests', 'browser', 'package.json'));
const { chromium } = require('playwright-core');

const args = process.argv.slice(2);
const flag = (name, dflt) => {
  const i = args.indexOf(name);
  if (i < 0) return dflt;
  const v = args[i + 1];
  args.splice(i, 2);
  return v;
};
const generations = Number(flag('--generations', '1000000'));
const every = flag('--every', null);
const webDir = flag('--web-dir', null);
// --page URL-PATH: open that page instead of the job's (`/` measures the page not watching).
const pagePath = flag('--page', null);
// --eval JS: run JS in the page once it is open (to switch a part off while profiling).
const evalJs = flag('--eval', null);
const [binary, portArg] = args;
if (!binary) {
  console.error('usage: node benches/viewer/bench.mjs BINARY [PORT] [--generations N] [--every N] [--web-dir DIR]');
  process.exit(2);
}
const port = Number(portArg || 18095);
const base = `http://127.0.0.1:${port}`;

const serverArgs = ['serve', '--addr', `127.0.0.1:${port}`, '--max-generations', String(generations * 2), '--job-time-limit-ms', '600000'];
if (webDir) serverArgs.push('--web-dir', webDir);
const server = spawn(binary, serverArgs, { stdio: ['ignore', 'ignore', 'inherit'], env: { ...process.env, RUST_LOG: 'warn' } });
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));
let browser;

async function api(method, path, body) {
  const r = await fetch(base + path, { method, headers: body ? { 'Content-Type': 'application/json' } : {}, body: body ? JSON.stringify(body) : undefined });
  return r.json();
}

/**
 * CPU seconds used so far by this process's descendants, by kind: `renderer` (the
 * page's process, every thread of it), `browser` (every other chromium process) and
 * `server`. CPU time, unlike a task's wall time, does not grow when other work on the
 * machine takes the cores.
 */
function cpuSeconds(serverPid) {
  const procs = new Map();
  for (const name of readdirSync('/proc')) {
    if (!/^\d+$/.test(name)) continue;
    try {
      const stat = readFileSync(`/proc/${name}/stat`, 'utf8');
      const fields = stat.slice(stat.lastIndexOf(')') + 2).split(' ');
      const cmd = readFileSync(`/proc/${name}/cmdline`, 'utf8');
      procs.set(Number(name), { ppid: Number(fields[1]), cpu: (Number(fields[11]) + Number(fields[12])) / 100, cmd });
    } catch {
      // gone meanwhile
    }
  }
  const out = { renderer: 0, browser: 0, server: 0 };
  for (const [pid, p] of procs) {
    let a = p.ppid;
    while (a > 1 && a !== process.pid) a = procs.has(a) ? procs.get(a).ppid : 0;
    if (a !== process.pid) continue;
    if (pid === serverPid) out.server += p.cpu;
    else if (p.cmd.includes('--type=renderer')) out.renderer += p.cpu;
    else out.browser += p.cpu;
  }
  return out;
}

async function metrics(cdp) {
  const { metrics: list } = await cdp.send('Performance.getMetrics');
  return Object.fromEntries(list.map((m) => [m.name, m.value]));
}

async function heapAfterGc(cdp) {
  await cdp.send('HeapProfiler.collectGarbage');
  await sleep(200);
  await cdp.send('HeapProfiler.collectGarbage');
  return (await metrics(cdp)).JSHeapUsedSize;
}

const quantile = (xs, q) => {
  if (!xs.length) return null;
  const s = [...xs].sort((a, b) => a - b);
  return s[Math.min(s.length - 1, Math.floor(q * s.length))];
};
const round = (v, d = 1) => (v == null ? null : Number(v.toFixed(d)));

try {
  for (let i = 0; ; i++) {
    try {
      if ((await fetch(`${base}/readyz`)).ok) break;
    } catch {
      // not yet listening
    }
    if (i > 100) throw new Error('the server did not become ready');
    await sleep(100);
  }
  browser = await chromium.launch({
    executablePath: process.env.CHROMIUM || '/usr/bin/chromium',
    args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-background-networking', '--disable-component-update', '--disable-sync', '--no-first-run', '--disable-quic', '--enable-precise-memory-info'],
  });
  const page = await browser.newPage({ viewport: { width: 1400, height: 1000 } });
  const errors = [];
  page.on('pageerror', (e) => errors.push(e.message));
  const cdp = await page.context().newCDPSession(page);
  await cdp.send('Performance.enable', { timeDomain: 'timeTicks' });

  // The idle page: the examples loaded, no job.
  await page.goto(`${base}/`);
  await page.getByTestId('example-select').locator('option[value="paper-ex1-iso"]').waitFor({ state: 'attached' });
  await sleep(1000);
  const idleHeap = await heapAfterGc(cdp);

  const problem = JSON.parse(readFileSync(join(repo, 'examples', 'paper-ex1-iso.json'), 'utf8'));
  const job = await api('POST', '/v1/jobs', { problem, solver: { method: 'ep', encoding: 'normal', seed: 1, max_generations: generations, max_evaluations: generations * 1000 }, online: false });
  if (!job.id) throw new Error(`the job was refused: ${JSON.stringify(job)}`);
  await page.goto(pagePath ? base + pagePath : `${base}/jobs/${job.id}${every ? `?every=${every}` : ''}`);

  if (evalJs) {
    await page.waitForFunction(() => window.graspForce);
    await page.evaluate(evalJs);
  }
  // Frame times: the intervals between animation frames, as the page's own loop sees them.
  await page.evaluate(() => {
    window.__frames = [];
    let last = performance.now();
    const tick = (t) => {
      window.__frames.push(t - last);
      last = t;
      requestAnimationFrame(tick);
    };
    requestAnimationFrame(tick);
  });

  const samples = [];
  let prev = { m: await metrics(cdp), t: Date.now(), gen: 0, cpu: cpuSeconds(server.pid) };
  let view;
  for (;;) {
    await sleep(1000);
    const m = await metrics(cdp);
    const t = Date.now();
    const cpu = cpuSeconds(server.pid);
    view = await api('GET', `/v1/jobs/${job.id}`);
    const dt = (m.Timestamp - prev.m.Timestamp) || (t - prev.t) / 1000;
    samples.push({
      busy: (m.TaskDuration - prev.m.TaskDuration) / dt,
      script: (m.ScriptDuration - prev.m.ScriptDuration) / dt,
      layout: (m.LayoutDuration + m.RecalcStyleDuration - prev.m.LayoutDuration - prev.m.RecalcStyleDuration) / dt,
      heap: m.JSHeapUsedSize,
      renderer: (cpu.renderer - prev.cpu.renderer) / ((t - prev.t) / 1000),
      chromium: (cpu.renderer + cpu.browser - prev.cpu.renderer - prev.cpu.browser) / ((t - prev.t) / 1000),
      server: (cpu.server - prev.cpu.server) / ((t - prev.t) / 1000),
      gensPerSec: (view.generation - prev.gen) / ((t - prev.t) / 1000),
      running: view.state === 'running',
    });
    prev = { m, t, gen: view.generation, cpu };
    if (!['queued', 'running'].includes(view.state)) break;
  }
  const streaming = samples.filter((s) => s.running && s.gensPerSec > 0);
  const frames = await page.evaluate(() => window.__frames.splice(0));
  // The page catches up with the finished job: its state and last generation shown.
  const caughtUp = Date.now();
  if (!pagePath) await page
    .waitForFunction((g) => document.querySelector('[data-testid=generation]').textContent.replace(/,/g, '') === String(g) && document.querySelector('[data-testid=job-state]').textContent === 'done', view.generation, { timeout: 20_000 })
    .catch(() => {});
  const catchUpMs = Date.now() - caughtUp;
  const page_ = await page.evaluate(() => {
    const w = window.graspForce.main;
    if (!w) return null;
    return { events: w.events, every: w.every, lagged: w.lagged, points: w.series.length, stride: w.series.stride, shownGeneration: document.querySelector('[data-testid=generation]').textContent, state: document.querySelector('[data-testid=job-state]').textContent };
  });
  await sleep(1500);
  const endHeap = await heapAfterGc(cdp);
  const perfMemory = await page.evaluate(() => performance.memory.usedJSHeapSize);
  const mean = (f) => streaming.reduce((s, x) => s + f(x), 0) / Math.max(1, streaming.length);
  console.log(
    JSON.stringify(
      {
        generations: view.generation,
        state: view.state,
        stream_every: every ? Number(every) : 'adaptive',
        seconds_streaming: streaming.length,
        server_generations_per_second: Math.round(mean((s) => s.gensPerSec)),
        main_thread_busy_share: round(mean((s) => s.busy), 3),
        main_thread_busy_share_max: round(Math.max(...streaming.map((s) => s.busy)), 3),
        renderer_cpu_share: round(mean((s) => s.renderer), 3),
        chromium_cpu_share: round(mean((s) => s.chromium), 3),
        server_cpu_share: round(mean((s) => s.server), 3),
        script_share: round(mean((s) => s.script), 3),
        style_layout_share: round(mean((s) => s.layout), 3),
        per_second: streaming.map((s) => [round(s.busy, 2), round(s.renderer, 2), Math.round(s.gensPerSec)]),
        frame_ms_p50: round(quantile(frames, 0.5)),
        frame_ms_p95: round(quantile(frames, 0.95)),
        frame_ms_max: round(Math.max(...frames)),
        frames: frames.length,
        heap_idle_page_mb: round(idleHeap / 1e6, 2),
        heap_while_streaming_max_mb: round(Math.max(...streaming.map((s) => s.heap)) / 1e6, 2),
        heap_after_job_mb: round(endHeap / 1e6, 2),
        performance_memory_mb: round(perfMemory / 1e6, 2),
        page_caught_up_ms: pagePath ? null : catchUpMs,
        page: page_,
        errors,
      },
      null,
      1,
    ),
  );
} finally {
  if (browser) await browser.close();
  server.kill('SIGTERM');
}
