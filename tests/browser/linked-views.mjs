// Browser test of the study page's linked views: one filter for every plot and table, kept in
// the URL and through redraws (web/src/filter.js). A real `jetcodesign serve` on a fresh
// database runs a small study; Debian's Chromium (headless, through playwright-core) brushes one
// axis of the parallel coordinates with the mouse while the study runs, box-selects in the
// Pareto view, reloads the URL, and hovers points. Every check compares what the page draws with
// the study's evaluations from the API, filtered here independently of the page's code.
//
//   node tests/browser/linked-views.mjs PATH/TO/jetcodesign
//
// Run by tests/it/browser.rs. Screenshots go to artifacts/linked-views/. The last line is
// "N passed, N failed"; the exit code is non-zero on any failure.
import { mkdirSync, mkdtempSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';

import { CHROMIUM, CHROMIUM_ARGS, checks, chromium, repo, runChecked, startServer, stopServer } from './harness.mjs';

const ARTIFACTS = join(repo, 'artifacts', 'linked-views');
const TOTAL_TIMEOUT_MS = 6 * 60 * 1000;
// Axis order of the parallel coordinates (charts.js): 8 parameters, 8 log10 weights, MSE, E.
const AXIS_MSE = 16;
const AXIS_E = 17;

const binary = process.argv[2];
// The server's flights on two threads (the server inherits this process's environment).
process.env.RAYON_NUM_THREADS = '2';
if (!binary) {
  console.error('usage: node tests/browser/linked-views.mjs PATH/TO/jetcodesign');
  process.exit(2);
}

let server = null;
const { check, summary, success } = checks();

// ---- the expected answers, from the API's evaluations ------------------------------------------

function statusOf(e) {
  if (e.feasible && Number.isFinite(e.mse_total_m2) && Number.isFinite(e.energy_j)) return 'feasible';
  return e.pruned ? 'pruned' : 'infeasible';
}

/** The ranges of a query string: {key: [[lo, hi], ...]} for the keys asked for. */
function rangesOf(search, keys) {
  const q = new URLSearchParams(search);
  const out = {};
  for (const k of keys) {
    if (q.has(k)) out[k] = q.get(k).split(',').map((iv) => iv.split('..').map(Number));
  }
  return out;
}

/** The evaluations inside every range (an objective of a pruned flight is its lower bound). */
function inside(evals, ranges) {
  const value = (e, key) => {
    if (key === 'mse_total_m2' || key === 'energy_j') {
      const s = statusOf(e);
      return s === 'feasible' ? e[key] : s === 'pruned' ? e.pruned[key] : NaN;
    }
    return e.weights[key];
  };
  return evals.filter((e) => Object.entries(ranges).every(([k, ivs]) => ivs.some(([lo, hi]) => value(e, k) >= lo && value(e, k) <= hi)));
}

/** Ids of the feasible rows no other feasible row dominates (both objectives minimised). */
function frontIds(evals) {
  const f = evals.filter((e) => statusOf(e) === 'feasible');
  return f.filter((a) => !f.some((b) => b.mse_total_m2 <= a.mse_total_m2 && b.energy_j <= a.energy_j
    && (b.mse_total_m2 < a.mse_total_m2 || b.energy_j < a.energy_j))).map((e) => e.evaluation_id);
}

const sorted = (ids) => [...ids].sort((a, b) => a - b);
const same = (a, b) => JSON.stringify(sorted(a)) === JSON.stringify(sorted(b));

/** What the page draws: ids of the Pareto view's feasible, infeasible and pruned traces, the front table's rows. */
async function drawn(page) {
  return page.evaluate(() => {
    const gd = document.getElementById('pareto-plot');
    const ids = (i) => [...(gd.data[i]?.customdata ?? [])];
    return {
      feasible: ids(0), front: ids(1), infeasible: ids(2), pruned: ids(3),
      table: [...document.querySelectorAll('#front-table tbody tr[data-eval]')].map((r) => Number(r.dataset.eval)),
      frontTitle: document.getElementById('front-title').textContent,
      brushes: document.getElementById('parcoords-plot').data?.[0]?.dimensions.map((d) => d.constraintrange ?? null) ?? [],
      lines: document.getElementById('parcoords-plot').data?.[0]?.dimensions?.[0]?.values?.length ?? 0,
      draws: window.jcStudy.draws,
    };
  });
}

/** Checks everything the page draws against the API's evaluations and the ranges in its URL. */
async function checkFiltered(page, url, studyId, keys, when) {
  const evals = await (await fetch(`${url}/api/studies/${studyId}/evaluations`)).json();
  const ranges = rangesOf(new URL(page.url()).search, keys);
  const want = inside(evals, ranges);
  const by = (s) => want.filter((e) => statusOf(e) === s).map((e) => e.evaluation_id);
  const got = await drawn(page);
  check(`${when}: the Pareto view draws exactly the feasible flights in the ranges`, same(got.feasible, by('feasible')),
    `${got.feasible.length} drawn, ${by('feasible').length} of ${evals.filter((e) => statusOf(e) === 'feasible').length} feasible in ${JSON.stringify(ranges)}`);
  check(`${when}: the infeasible strip and the pruned flights are filtered too`,
    same(got.infeasible, by('infeasible')) && same(got.pruned, by('pruned')),
    `infeasible ${got.infeasible.length}/${by('infeasible').length}, pruned ${got.pruned.length}/${by('pruned').length}`);
  const front = frontIds(want);
  check(`${when}: the front table and the drawn front are the front of the filtered flights`,
    same(got.table, front) && same(got.front, front), `table ${JSON.stringify(sorted(got.table))}, expected ${JSON.stringify(sorted(front))}`);
  check(`${when}: the front is labelled as the filtered flights' own`,
    got.frontTitle === `Front of the ${want.length} filtered flights`, JSON.stringify(got.frontTitle));
  return { evals, ranges, want, got };
}

/** Brushes parallel-coordinates axis `axis` with the mouse, between fractions `a` and `b` of its height from the top. */
async function brushAxis(page, axis, a, b) {
  await page.evaluate(() => document.getElementById('parcoords-plot').scrollIntoView({ block: 'center' }));
  await page.waitForTimeout(300);
  // Each axis' brush area is a transparent rect along its line (Plotly's parcoords).
  const box = await page.evaluate((i) => {
    const rects = [...document.querySelectorAll('#parcoords-plot .axis-brush rect.background')];
    const r = rects[i].getBoundingClientRect();
    return { x: r.left + r.width / 2, top: r.top, height: r.height, count: rects.length };
  }, axis);
  if (box.count !== 18) throw new Error(`parcoords has ${box.count} axes, not 18`);
  await page.mouse.move(box.x, box.top + a * box.height);
  await page.mouse.down();
  await page.mouse.move(box.x, box.top + ((a + b) / 2) * box.height, { steps: 5 });
  await page.mouse.move(box.x, box.top + b * box.height, { steps: 5 });
  await page.mouse.up();
}

async function run() {
  mkdirSync(ARTIFACTS, { recursive: true });
  const work = mkdtempSync(join(tmpdir(), 'jc-linked-'));
  const { child, url } = await startServer(binary, join(work, 'studies.db'));
  server = child;
  let context;
  try {
    context = await chromium.launchPersistentContext(join(work, 'profile'), {
      executablePath: CHROMIUM, headless: true, args: CHROMIUM_ARGS, viewport: { width: 1600, height: 1000 },
    });
    const page = context.pages()[0] ?? await context.newPage();
    const errors = [];
    page.on('pageerror', (e) => errors.push(e.message));
    page.on('console', (m) => { if (m.type() === 'error') errors.push(m.text()); });
    page.setDefaultTimeout(30000);

    // A study of 8 flights a generation, long enough to be running while the test brushes, and
    // stopped once a generation has streamed in after the brush; started over the API as the form does.
    const created = await (await fetch(`${url}/api/studies`, {
      method: 'POST', headers: { 'Content-Type': 'application/json' },
      body: JSON.stringify({ preset: 'paper-50', k: 3, population: 8, generations: 40, design_count: 50, track: 'short', seed: 29 }),
    })).json();
    const studyId = created.id;
    const keys = [];
    await page.goto(`${url}/studies/${studyId}`);
    const rangeKeys = await page.evaluate(() => {
      const p = JSON.parse(document.getElementById('app').dataset.page);
      return ['mse_total_m2', 'energy_j', ...p.params.map((x) => x.name), ...p.weights];
    });
    keys.push(...rangeKeys);

    // 1. While the study runs: brush the E axis once at least 3 feasible flights are drawn.
    await page.waitForFunction(() => (document.getElementById('parcoords-plot').data?.[0]?.dimensions?.[0]?.values?.length ?? 0) >= 3,
      null, { timeout: 180000 });
    await brushAxis(page, AXIS_E, 0.5, 0.97);
    await page.waitForFunction(() => new URLSearchParams(location.search).has('energy_j'), null, { timeout: 5000 }).catch(() => {});
    const brushedAt = await page.evaluate(() => ({
      draws: window.jcStudy.draws, evaluations: window.jcStudy.evaluations,
      state: document.getElementById('state-badge').textContent,
    }));
    const search = new URL(page.url()).search;
    const brushed = rangesOf(search, ['energy_j']).energy_j;
    check('a brush on the E axis puts its range in the URL', brushed?.length === 1 && brushed[0][0] < brushed[0][1], page.url());
    check('the brush is the filter\'s only range', Object.keys(rangesOf(search, keys)).length === 1, search);
    await page.screenshot({ path: join(ARTIFACTS, '1-brushed.png'), fullPage: true });

    // 2. The study keeps streaming: the brush survives the live redraws of a whole generation;
    //    then the study is stopped and the views hold exactly the flights in the range.
    await page.waitForFunction((n) => window.jcStudy.evaluations >= n, brushedAt.evaluations + 8, { timeout: 180000 });
    await page.waitForTimeout(900);
    const streaming = await page.evaluate(() => ({
      draws: window.jcStudy.draws, evaluations: window.jcStudy.evaluations,
      state: document.getElementById('state-badge').textContent,
      brush: document.getElementById('parcoords-plot').data[0].dimensions[17].constraintrange ?? null,
    }));
    check('the live redraws keep the brush on the parallel coordinates',
      brushedAt.state === 'running' && streaming.draws > brushedAt.draws && JSON.stringify(streaming.brush) === JSON.stringify(brushed[0]),
      `brushed while ${brushedAt.state} at ${brushedAt.evaluations} flights; ${streaming.draws - brushedAt.draws} redraws and `
      + `${streaming.evaluations - brushedAt.evaluations} flights later the brush is ${JSON.stringify(streaming.brush)}`);
    await fetch(`${url}/api/studies/${studyId}/stop`, { method: 'POST' });
    await page.waitForFunction(() => document.getElementById('state-badge').textContent === 'stopped', null, { timeout: 120000 });
    await page.waitForTimeout(1200);
    const live = await checkFiltered(page, url, studyId, keys, 'after the live study stopped');
    const liveBrush = live.got.brushes[AXIS_E];
    check('the stopped study\'s page keeps the brush', JSON.stringify(liveBrush) === JSON.stringify(brushed[0]), JSON.stringify(liveBrush));
    check('the range removes some flights and keeps some feasible ones',
      live.want.length < live.evals.length && live.got.feasible.length >= 2,
      `${live.want.length} of ${live.evals.length} kept, ${live.got.feasible.length} feasible`);
    const outside = live.evals.filter((e) => !live.want.includes(e)).map((e) => e.evaluation_id);
    check('no flight outside the range is drawn', !outside.some((id) => live.got.feasible.includes(id) || live.got.infeasible.includes(id)),
      `${outside.length} outside`);

    // 3. A forced redraw (the log-axes switch redraws every view) keeps the filter.
    await page.uncheck('#log-axes');
    await page.waitForTimeout(900);
    const redrawn = await checkFiltered(page, url, studyId, keys, 'after a forced redraw');
    check('the forced redraw kept the brush', JSON.stringify(redrawn.got.brushes[AXIS_E]) === JSON.stringify(liveBrush),
      JSON.stringify(redrawn.got.brushes[AXIS_E]));
    await page.check('#log-axes');
    await page.waitForTimeout(900);

    // 4. The URL reopens the same view: same rows, the brush restored on its axis.
    const link = page.url();
    await page.goto('about:blank');
    await page.goto(link);
    await page.waitForFunction(() => document.getElementById('state-badge').textContent === 'stopped'
      && (document.getElementById('pareto-plot').data?.length ?? 0) > 0);
    await page.waitForTimeout(1200);
    const reopened = await checkFiltered(page, url, studyId, keys, 'the link reopened');
    check('the reopened page draws the same flights', same(reopened.got.feasible, live.got.feasible) && same(reopened.got.table, live.got.table),
      `${reopened.got.feasible.length} vs ${live.got.feasible.length}`);
    check('the reopened page restores the brush on the E axis',
      JSON.stringify(reopened.got.brushes[AXIS_E]) === JSON.stringify(liveBrush) && reopened.got.brushes.filter(Boolean).length === 1,
      JSON.stringify(reopened.got.brushes));
    const chips = await page.$$eval('#filter-ranges li', (li) => li.map((x) => x.dataset.key));
    check('the filter bar lists the range', JSON.stringify(chips) === '["energy_j"]', JSON.stringify(chips));

    // 5. A box select in the Pareto view filters the parallel coordinates and the table.
    await page.evaluate(() => window.scrollTo(0, 0));
    await page.waitForTimeout(300);
    const pts = await page.evaluate(() => {
      const gd = document.getElementById('pareto-plot');
      return [...gd.querySelectorAll('.subplot.xy .scatterlayer .trace:first-of-type path.point')].map((p) => {
        const r = p.getBoundingClientRect();
        return { x: r.left + r.width / 2, y: r.top + r.height / 2 };
      });
    });
    const xs = [...new Set(pts.map((p) => p.x))].sort((a, b) => a - b);
    // The box: from left of every point to midway between the two middle x positions, all heights.
    const cut = xs.length >= 2 ? (xs[Math.floor(xs.length / 2) - 1] + xs[Math.floor(xs.length / 2)]) / 2 : xs[0] + 5;
    const ys = pts.map((p) => p.y);
    const boxPx = { x0: Math.min(...xs) - 8, x1: cut, y0: Math.min(...ys) - 8, y1: Math.max(...ys) + 8 };
    // The box's corners in data values, from the plot's own axes (log10 inside Plotly), before
    // the filtered redraw rescales them.
    const boxData = await page.evaluate((b) => {
      const gd = document.getElementById('pareto-plot');
      const xa = gd._fullLayout.xaxis;
      const ya = gd._fullLayout.yaxis;
      const rect = gd.getBoundingClientRect();
      const dx = (px) => 10 ** xa.p2l(px - rect.left - xa._offset);
      const dy = (py) => 10 ** ya.p2l(py - rect.top - ya._offset);
      return { x: [dx(b.x0), dx(b.x1)], y: [dy(b.y1), dy(b.y0)], log: xa.type === 'log' && ya.type === 'log' };
    }, boxPx);
    await page.click('#pareto-plot .modebar-btn[data-val="select"]');
    await page.mouse.move(boxPx.x0, boxPx.y0);
    await page.mouse.down();
    await page.mouse.move((boxPx.x0 + boxPx.x1) / 2, (boxPx.y0 + boxPx.y1) / 2, { steps: 5 });
    await page.mouse.move(boxPx.x1, boxPx.y1, { steps: 5 });
    await page.mouse.up();
    await page.waitForFunction(() => new URLSearchParams(location.search).has('mse_total_m2'), null, { timeout: 5000 }).catch(() => {});
    await page.waitForTimeout(900);
    const boxed = await checkFiltered(page, url, studyId, keys, 'after a box select');
    const r = boxed.ranges;
    // The box's ends within 1 % of the corners dragged (a pixel on these log axes is ~0.2 %).
    const near = (a, b) => Math.abs(a - b) <= 1e-2 * Math.abs(b);
    check('the box select sets the objective ranges of the box (log axes)', boxData.log && r.mse_total_m2 && r.energy_j
      && near(r.mse_total_m2[0][0], boxData.x[0]) && near(r.mse_total_m2[0][1], boxData.x[1])
      && near(r.energy_j[0][0], Math.max(boxData.y[0], brushed[0][0])) && near(r.energy_j[0][1], Math.min(boxData.y[1], brushed[0][1])),
      `URL ${JSON.stringify(r)}, box ${JSON.stringify(boxData)}`);
    check('the box select keeps fewer feasible flights than the brush alone',
      boxed.got.feasible.length < live.got.feasible.length && boxed.got.feasible.length >= 1,
      `${boxed.got.feasible.length} of ${live.got.feasible.length}`);
    const pc = boxed.got.brushes;
    check('the box select filters the parallel coordinates (brushes on MSE and E)',
      Array.isArray(pc[AXIS_MSE]) && near(pc[AXIS_MSE][0], r.mse_total_m2[0][0]) && near(pc[AXIS_MSE][1], r.mse_total_m2[0][1])
      && Array.isArray(pc[AXIS_E]) && near(pc[AXIS_E][0], r.energy_j[0][0]) && near(pc[AXIS_E][1], r.energy_j[0][1]),
      JSON.stringify(pc));
    await page.screenshot({ path: join(ARTIFACTS, '2-box.png'), fullPage: true });

    // 6. Hover: a front-table row lights its line in the parallel coordinates (the others grey),
    //    its ring in the Pareto view and its whole record in the hover card.
    const rowId = boxed.got.table[0];
    await page.hover(`#front-table tbody tr[data-eval="${rowId}"]`);
    await page.waitForTimeout(700);
    const hovered = await page.evaluate(() => {
      const pc = document.getElementById('parcoords-plot').data[0];
      const card = document.getElementById('hover-card');
      const gd = document.getElementById('pareto-plot');
      return {
        colours: pc.line.color, cmax: pc.line.cmax,
        card: card.hidden ? null : card.dataset.eval,
        parts: Object.fromEntries([...card.querySelectorAll('table[data-part]')].map((t) => [t.dataset.part, t.querySelectorAll('tr').length])),
        ring: gd.data.find((t) => t.name === 'hovered')?.customdata ?? null,
        row: [...document.querySelectorAll('#front-table tr.hovered')].map((r) => Number(r.dataset.eval)),
      };
    });
    check('hovering a table row greys every other parallel-coordinates line',
      hovered.colours.filter((c) => c === 1).length === 1 && hovered.colours.length === boxed.got.lines && hovered.cmax === 1,
      `${hovered.colours.filter((c) => c === 1).length} highlighted of ${hovered.colours.length}`);
    check('the hovered row\'s record is in the hover card', hovered.card === String(rowId)
      && hovered.parts.params === 8 && hovered.parts.weights === 8 && hovered.parts.objectives === 2 && hovered.parts.diagnostics > 0,
      JSON.stringify(hovered));
    check('the hovered row is ringed in the Pareto view', JSON.stringify(hovered.ring) === JSON.stringify([rowId]),
      JSON.stringify(hovered.ring));
    await page.screenshot({ path: join(ARTIFACTS, '3-hover.png'), fullPage: true });
    // A Pareto point hovered lights the same row.
    await page.evaluate(() => window.scrollTo(0, 0));
    await page.waitForTimeout(300);
    const point = await page.evaluate((id) => {
      const gd = document.getElementById('pareto-plot');
      const i = gd.data[0].customdata.indexOf(id);
      const p = gd.querySelectorAll('.subplot.xy .scatterlayer .trace:first-of-type path.point')[i];
      const b = p.getBoundingClientRect();
      return { x: b.left + b.width / 2, y: b.top + b.height / 2 };
    }, rowId);
    await page.mouse.move(5, 5);
    await page.waitForTimeout(500);
    await page.mouse.move(point.x, point.y, { steps: 3 });
    await page.mouse.move(point.x + 1, point.y, { steps: 2 });
    await page.waitForTimeout(700);
    const fromPlot = await page.evaluate(() => ({
      row: [...document.querySelectorAll('#front-table tr.hovered')].map((r) => Number(r.dataset.eval)),
      card: document.getElementById('hover-card').dataset.eval ?? null,
      colours: document.getElementById('parcoords-plot').data[0].line.color.filter((c) => c === 1).length,
    }));
    check('hovering a Pareto point lights its table row, its line and its card',
      JSON.stringify(fromPlot.row) === JSON.stringify([rowId]) && fromPlot.card === String(rowId) && fromPlot.colours === 1,
      JSON.stringify(fromPlot));

    // 7. Clearing the filter brings every flight back, with no brush left.
    await page.mouse.move(5, 5);
    await page.click('#filter-clear');
    await page.waitForTimeout(900);
    const cleared = await drawn(page);
    const all = boxed.evals;
    check('clearing the filter draws every flight and the study\'s own front',
      same(cleared.feasible, all.filter((e) => statusOf(e) === 'feasible').map((e) => e.evaluation_id))
      && same(cleared.table, frontIds(all)) && cleared.brushes.every((b) => b === null) && cleared.frontTitle === 'Current front'
      && !new URL(page.url()).search.includes('..'),
      `${cleared.feasible.length} feasible, brushes ${JSON.stringify(cleared.brushes.filter(Boolean))}, ${page.url()}`);
    check('no script errors on the page', errors.length === 0, errors.join(' | '));
  } finally {
    await context?.close().catch(() => {});
    await stopServer(child);
    rmSync(work, { recursive: true, force: true });
  }
}

await runChecked(run, { timeoutMs: TOTAL_TIMEOUT_MS, check, summary, success, server: () => server });
