// Unit tests of the page's pure modules (no browser): the SSE parser the page reads its
// event streams with, and the bounded convergence series.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { SseParser } from '../../web/sse.js';
import { Series, alignGenerations, bestSoFar, feasibleViolation, optimumFromAnswer, FEASIBILITY_TOLERANCE } from '../../web/series.js';
import { fmtAxis } from '../../web/format.js';

function parseAll(chunks) {
  const events = [];
  const p = new SseParser((e) => events.push(e));
  for (const c of chunks) p.push(c);
  return { events, parser: p };
}

const STREAM =
  ': keep-alive\n\nid: 7\nevent: snapshot\ndata: {"a":1}\n\nid: 8\nevent: progress\ndata: {"generation":1}\n\n' +
  'data: line one\ndata: line two\n\nevent: ignored-without-data\n\nid: 9\nevent: done\ndata: {}\n\n';

test('SSE: events, ids, comments and multi-line data', () => {
  const { events, parser } = parseAll([STREAM]);
  assert.deepEqual(
    events.map((e) => [e.event, e.id, e.data]),
    [
      ['snapshot', '7', '{"a":1}'],
      ['progress', '8', '{"generation":1}'],
      ['message', '8', 'line one\nline two'],
      ['done', '9', '{}'],
    ],
  );
  assert.equal(parser.lastId, '9');
});

test('SSE: the same events however the stream is cut into chunks', () => {
  const whole = parseAll([STREAM]).events;
  for (let size = 1; size <= 13; size++) {
    const chunks = [];
    for (let i = 0; i < STREAM.length; i += size) chunks.push(STREAM.slice(i, i + size));
    assert.deepEqual(parseAll(chunks).events, whole, `chunks of ${size}`);
  }
});

test('SSE: CRLF and CR line ends, also split between chunks', () => {
  const crlf = STREAM.replace(/\n/g, '\r\n');
  const cr = STREAM.replace(/\n/g, '\r');
  const whole = parseAll([STREAM]).events;
  assert.deepEqual(parseAll([crlf]).events, whole);
  assert.deepEqual(parseAll([cr]).events, whole);
  for (let cut = 1; cut < crlf.length; cut += 3) {
    assert.deepEqual(parseAll([crlf.slice(0, cut), crlf.slice(cut)]).events, whole, `crlf cut at ${cut}`);
  }
  // A field without a colon, and "data:" without a space.
  assert.deepEqual(parseAll(['data\n\ndata:x\n\n']).events.map((e) => e.data), ['', 'x']);
});

function progress(generation, loadVersion = 0, norm = 10 / (generation + 1)) {
  return { generation, evaluations: generation * 16, population: 32, best_energy: norm, best_norm: norm, best_normal_norm: norm / 2, violation: 0, elapsed_ms: generation / 100, load_version: loadVersion };
}

test('Series: a million generations stay within the cap, the stride doubling', () => {
  const s = new Series(1024);
  for (let g = 1; g <= 1_000_000; g++) s.addProgress(progress(g));
  assert.ok(s.length <= 1024 + 1, `kept ${s.length} points`);
  assert.ok(s.length >= 256, `kept only ${s.length} points`);
  assert.ok(s.stride >= 1024, `stride ${s.stride}`);
  // Sorted, on the stride (but the first point, pinned), and the newest record is drawn.
  const cols = s.columns();
  for (let i = 1; i < cols.gen.length; i++) assert.ok(cols.gen[i] > cols.gen[i - 1]);
  for (let i = 1; i < s.gen.length; i++) assert.equal(s.gen[i] % s.stride, 0, `point ${s.gen[i]} off stride ${s.stride}`);
  assert.equal(cols.gen[cols.gen.length - 1], 1_000_000);
  assert.equal(s.addProgress(progress(999_999)), false, 'an older generation is refused');
});

test('Series: load versions are pinned, history replaces, optimum by version', () => {
  const s = new Series(64);
  for (let g = 1; g <= 500; g++) s.addProgress(progress(g, g < 300 ? 0 : 1));
  const first1 = s.gen[s.lv.indexOf(1)];
  assert.equal(first1, 300, 'the first point of load v1 is kept');
  for (let g = 501; g <= 50_000; g++) s.addProgress(progress(g, 1));
  assert.ok(s.gen.includes(300), 'and survives compaction');
  assert.ok(s.gen.includes(1));

  s.fromHistory({
    dropped_loads: 0,
    finished: null,
    loads: [
      { load_version: 0, from_generation: 0, load: { force: [0, 0, -5] }, optimum: { status: 'optimal', norm: 4, normal_norm: 3, feasible: true }, points: [1, 2, 4].map((g) => ({ ...progress(g), improved: true })), latest: progress(9) },
      { load_version: 1, from_generation: 9, load: { force: [0, 1, -5] }, optimum: { status: 'infeasible', norm: 1, normal_norm: 1, feasible: false }, points: [10, 12].map((g) => ({ ...progress(g, 1), improved: false })), latest: null },
    ],
  });
  assert.deepEqual(s.gen, [1, 2, 4, 9, 10, 12]);
  assert.deepEqual(s.lv, [0, 0, 0, 0, 1, 1]);
  assert.deepEqual(s.optimum(0), { value: 4, status: 'optimal' });
  assert.deepEqual(s.optimum(1), { value: null, status: 'infeasible' }, 'an infeasible load has no optimum value');
  assert.equal(s.loads.get(1).fromGeneration, 9);
  s.objective = 'normal_norm';
  assert.deepEqual(optimumFromAnswer({ status: 'optimal', norm: 4, normal_norm: 3 }, s.objective), { value: 3, status: 'optimal' });
});

test('alignGenerations: the union of the generations, and where each series has them', () => {
  const { x, index } = alignGenerations([[1, 3, 5], [2, 3, 6], []]);
  assert.deepEqual(x, [1, 2, 3, 5, 6]);
  assert.deepEqual(index, [[0, -1, 1, 2, -1], [-1, 0, 1, -1, 2], [-1, -1, -1, -1, -1]]);
});

test('bestSoFar: the line never rises within a load, infeasible norms are kept apart, a new load starts afresh', () => {
  // Load v0: three infeasible bests (the first two below the feasible optimum, as the
  // paper's encoding draws them), then feasible ones that wobble; load v1 the same again.
  const y = [2.5, 2.4, 3, 80000, 60, 75, 5, 5.5, 1, 9, 7, 8];
  const viol = [0.3, 0.2, 0.1, 0, 1e-12, 0, FEASIBILITY_TOLERANCE, 0, 0.5, 0, 0, 2e-9];
  const lv = [0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 1];
  const { feasible, infeasible } = bestSoFar(y, viol, lv);
  assert.deepEqual(infeasible, [2.5, 2.4, 3, null, null, null, null, null, 1, null, null, null]);
  assert.deepEqual(feasible, [null, null, null, 80000, 60, 60, 5, 5, null, 9, 7, 7]);
  // Never rising within a load, and never one of the infeasible norms.
  for (let i = 1; i < y.length; i++) {
    if (lv[i] === lv[i - 1] && feasible[i] != null && feasible[i - 1] != null) assert.ok(feasible[i] <= feasible[i - 1], `rose at ${i}`);
  }
  // An infeasible best after the first feasible one is not drawn at all (the answer as it stands is the feasible one).
  assert.equal(infeasible[11], null);
  assert.equal(feasible[11], 7);
});

test('bestSoFar: gaps (null norms) carry the best so far; unknown violation counts as infeasible', () => {
  const { feasible, infeasible } = bestSoFar([null, 4, null, 3], [null, 0, 0, null], [0, 0, 0, 0]);
  assert.deepEqual(feasible, [null, 4, 4, 4]);
  assert.deepEqual(infeasible, [null, null, null, null]);
  assert.equal(feasibleViolation(null), false);
  assert.equal(feasibleViolation(FEASIBILITY_TOLERANCE), true);
  assert.equal(feasibleViolation(FEASIBILITY_TOLERANCE * 1.01), false);
});

test('fmtAxis: tick labels stay short', () => {
  assert.deepEqual([1, 250, 9999, 10000, 100000, 250000, 1e6, 2.5e6].map(fmtAxis), ['1', '250', '9999', '10k', '100k', '250k', '1M', '2.5M']);
  for (const v of [123456, 9876543, 100000000]) assert.ok(fmtAxis(v).length <= 5, `${v} -> ${fmtAxis(v)}`);
});
