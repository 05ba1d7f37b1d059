// Browser test of the dashboard: a real `jetcodesign serve` on a fresh database, driven by
// Debian's Chromium (headless, through playwright-core).
//
//   node tests/browser/dashboard.mjs PATH/TO/jetcodesign
//
// Run by tests/it/browser.rs (so `cargo test` covers it). Checks the form's field-level
// validation, starts a small study from the form, waits for points in the Pareto plot, clicks
// one, checks the meshcat canvas shows the scene (pixels that change when the robot is
// hidden), checks the time series, re-flies the bundle its detail panel links
// (tests/browser/bundle.mjs), stops a running study and deletes it from the list page.
// Screenshots go to artifacts/browser/. The last line is "N passed, N failed"; the exit code
// is non-zero on any failure.
import { spawn } from 'node:child_process';
import { mkdirSync, mkdtempSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join, resolve } from 'node:path';
import { checkBundleDownload } from './bundle.mjs';
import { CHROMIUM, CHROMIUM_ARGS, checks, chromium, repo, runChecked, startServer as serve, stopServer } from './harness.mjs';

const ARTIFACTS = join(repo, 'artifacts', 'browser');
// The public iRonCub-Mk3 CAD export, offered by the server as the robot `mk3`.
// tests/it/browser.rs passes its package root (the test kit's path, checked there); run by hand,
// it sits next to the repo.
const PUBLIC_ROOT = process.env.JC_REFERENCE_ROOT ?? resolve(repo, '../shared/reference/ironcub-models');
const PUBLIC_URDF = join(PUBLIC_ROOT, 'iRonCub-Mk3/iRonCub/robots/iRonCub-Mk3/model_stl.urdf');
const TOTAL_TIMEOUT_MS = 9 * 60 * 1000;

const binary = process.argv[2];
if (!binary) {
  console.error('usage: node tests/browser/dashboard.mjs PATH/TO/jetcodesign');
  process.exit(2);
}

/** The server process, so a timeout can end it too. */
let server = null;
const { check, summary, success } = checks();

/** Starts the server on a free port with the public model as `mk3`; resolves with {child, url}. */
function startServer(db) {
  return serve(binary, db, ['--model', `mk3=${PUBLIC_URDF}`, '--package-root', PUBLIC_ROOT]);
}

/** Runs the binary to its end; resolves with {code, output}. */
function runBinary(args) {
  return new Promise((resolveRun) => {
    const child = spawn(binary, args, { cwd: repo, stdio: ['ignore', 'pipe', 'pipe'], env: { ...process.env, RAYON_NUM_THREADS: '2' } });
    let output = '';
    child.stdout.on('data', (c) => { output += c; });
    child.stderr.on('data', (c) => { output += c; });
    child.on('exit', (code) => resolveRun({ code, output }));
  });
}

/** Distinct colours and the share of pixels that differ between two PNG screenshots. */
async function pixelStats(page, pngA, pngB) {
  return page.evaluate(async ([a, b]) => {
    const decode = async (b64) => {
      const img = new Image();
      img.src = `data:image/png;base64,${b64}`;
      await img.decode();
      const c = document.createElement('canvas');
      c.width = img.width;
      c.height = img.height;
      const ctx = c.getContext('2d');
      ctx.drawImage(img, 0, 0);
      return ctx.getImageData(0, 0, c.width, c.height).data;
    };
    const da = await decode(a);
    const colours = new Set();
    for (let i = 0; i < da.length; i += 4) colours.add((da[i] << 16) | (da[i + 1] << 8) | da[i + 2]);
    let changed = 0;
    if (b) {
      const db = await decode(b);
      for (let i = 0; i < Math.min(da.length, db.length); i += 4) {
        const d = Math.abs(da[i] - db[i]) + Math.abs(da[i + 1] - db[i + 1]) + Math.abs(da[i + 2] - db[i + 2]);
        if (d > 24) changed += 1;
      }
    }
    return { pixels: da.length / 4, distinct: colours.size, changed };
  }, [pngA.toString('base64'), pngB ? pngB.toString('base64') : null]);
}

/** Fills the new-study form; `values` maps field names to text. */
async function fillForm(page, values) {
  await page.selectOption('#f-preset', values.preset);
  await page.selectOption('#f-track', values.track);
  for (const [name, value] of Object.entries(values)) {
    if (name === 'preset' || name === 'track') continue;
    await page.fill(`#new-study [name="${name}"]`, String(value));
  }
}

/** Hovers and clicks the first feasible point of the Pareto plot (else the first infeasible one). */
async function clickFirstPoint(page, feasible) {
  const trace = feasible ? '.subplot.xy .scatterlayer .trace:first-of-type' : '.subplot.x2y2 .scatterlayer .trace';
  const box = await page.locator(`#pareto-plot ${trace} path.point`).first().boundingBox();
  await page.mouse.move(box.x + box.width / 2, box.y + box.height / 2);
  await page.waitForTimeout(200);
  await page.mouse.click(box.x + box.width / 2, box.y + box.height / 2);
}

/** Points drawn in the Pareto plot: feasible (trace 0) and infeasible (trace 2). */
async function paretoCounts(page) {
  return page.evaluate(() => {
    const gd = document.getElementById('pareto-plot');
    if (!gd?.data) return { feasible: 0, infeasible: 0 };
    return { feasible: gd.data[0].x.length, infeasible: gd.data[2].x.length };
  });
}

async function run() {
  // Only this run's screenshots: a failed step must not leave an older run's picture in its place.
  rmSync(ARTIFACTS, { recursive: true, force: true });
  mkdirSync(ARTIFACTS, { recursive: true });
  const work = mkdtempSync(join(tmpdir(), 'jc-browser-'));
  const { child, url } = await startServer(join(work, 'studies.db'));
  server = child;
  let context;
  try {
    context = await chromium.launchPersistentContext(join(work, 'profile'), {
      executablePath: CHROMIUM, headless: true, args: CHROMIUM_ARGS,
      viewport: { width: 1600, height: 1000 },
    });
    const page = context.pages()[0] ?? await context.newPage();
    const errors = [];
    page.on('pageerror', (e) => errors.push(e.message));
    // The form's validation step answers 422 on purpose; any other console error counts.
    page.on('console', (m) => {
      if (m.type() === 'error' && !/status of 422/.test(m.text())) errors.push(m.text());
    });
    page.on('dialog', (d) => d.accept());
    page.setDefaultTimeout(30000);

    // 1. The list page and the form's field-level validation (population must be even).
    await page.goto(`${url}/`);
    await page.waitForSelector('#studies tbody tr');
    check('studies page lists no study on a fresh database',
      (await page.textContent('#studies tbody')).includes('No studies yet'));
    // Seed 29: this study's front has three points, one of them a knee, and the weight slider
    // moves the compromise pick between the others.
    const study = { preset: 'paper-50', k: 3, population: 3, generations: 1, design_count: 50, track: 'short', seed: 29 };
    await fillForm(page, study);
    await page.click('#create-study');
    await page.waitForFunction(() => document.querySelector('.field-error[data-for="population"]').textContent !== '');
    const popError = await page.textContent('.field-error[data-for="population"]');
    check('a bad population is reported next to its field', /even/.test(popError), JSON.stringify(popError));
    await page.screenshot({ path: join(ARTIFACTS, '1-form-error.png'), fullPage: true });

    // 2. Start the small study from the form; the page moves to the study.
    await page.fill('#new-study [name="population"]', '4');
    await Promise.all([page.waitForURL(/\/studies\/\d+$/), page.click('#create-study')]);
    const studyId = Number(page.url().match(/\/studies\/(\d+)$/)[1]);
    check('the form opens the new study page', studyId > 0, page.url());

    // 3. Points arrive in the Pareto plot over the WebSocket.
    await page.waitForFunction(() => {
      const gd = document.getElementById('pareto-plot');
      return gd?.data && gd.data[0].x.length + gd.data[2].x.length > 0;
    }, null, { timeout: 120000 });
    const counts = await paretoCounts(page);
    check('the Pareto plot shows points', counts.feasible + counts.infeasible > 0, JSON.stringify(counts));
    // Let the 8 evaluations of the study finish, so every plot has its data.
    await page.waitForFunction(() => document.getElementById('state-badge').textContent === 'finished', null, { timeout: 180000 });
    await page.waitForTimeout(800);
    const final = await paretoCounts(page);
    check('all 8 evaluations of the finished study are plotted', final.feasible + final.infeasible === 8, JSON.stringify(final));
    const hv = await page.evaluate(() => document.getElementById('hv-plot').data[0].x.length);
    check('the hypervolume curve has both generations', hv === 2, `${hv} points`);
    const views = await page.evaluate(() => ({
      parcoords: document.getElementById('parcoords-plot').data?.[0]?.dimensions?.length ?? 0,
      designFronts: document.getElementById('design-fronts-plot').data.length,
      overlay: document.getElementById('overlay-plot').data.length,
      frontRows: document.querySelectorAll('#front-table tbody tr[data-eval]').length,
    }));
    if (final.feasible > 0) {
      check('parallel coordinates span 8 parameters, 8 weights and 2 objectives', views.parcoords === 18, `${views.parcoords} axes`);
      check('the front designs are drawn with the overall front', views.designFronts >= 2, `${views.designFronts} traces`);
      check('the front table lists the front', views.frontRows >= 1, `${views.frontRows} rows`);
    }
    check('the overlay shows this study\'s front', views.overlay === 1, `${views.overlay} series`);
    // Decision support: the marks on the Pareto plot and the front table's pseudo-weight and knee
    // columns are the server's picks (GET /api/studies/{id}/pick) for the weight slider's value.
    const pickApi = async (query) => (await fetch(`${url}/api/studies/${studyId}/pick?${query}`)).json();
    const picksAt = async (value) => {
      await page.$eval('#pick-weight', (el, v) => { el.value = v; el.dispatchEvent(new Event('input')); }, String(value));
      const weights = await page.$eval('#pick-weight', (el) => el.dataset.weights);
      await page.waitForFunction((w) => (document.getElementById('pareto-plot').data ?? [])
        .some((t) => t.name === 'compromise' && t.meta === w), weights, { timeout: 15000 });
      const marks = await page.evaluate(() => Object.fromEntries(document.getElementById('pareto-plot').data
        .filter((t) => ['knee', 'compromise', 'pseudo-weights pick'].includes(t.name))
        .map((t) => [t.name, { ids: [...t.customdata], x: [...t.x], y: [...t.y] }])));
      const [knee, compromise, pseudo] = await Promise.all([pickApi('method=knee'),
        pickApi(`method=compromise&weights=${weights}`), pickApi(`method=pseudo-weights&weights=${weights}`)]);
      const same = (mark, report) => JSON.stringify(mark.ids) === JSON.stringify(report.picked.map((e) => e.evaluation_id))
        && mark.x.every((x, i) => x === report.picked[i].mse_total_m2) && mark.y.every((y, i) => y === report.picked[i].energy_j);
      return { weights, marks, knee, compromise, pseudo, same: same(marks.knee, knee) && same(marks.compromise, compromise)
        && same(marks['pseudo-weights pick'], pseudo) && compromise.picked.length === 1 && pseudo.picked.length === 1 };
    };
    const towardsMse = await picksAt(0.9);
    check('the knee, compromise and pseudo-weights marks are the API\'s picks',
      towardsMse.same && towardsMse.knee.picked.length > 0,
      `${towardsMse.weights}: ${JSON.stringify(towardsMse.marks)}`);
    const towardsEnergy = await picksAt(0.1);
    check('moving the weight slider moves the compromise mark to the API\'s new pick', towardsEnergy.same
      && (towardsEnergy.compromise.front.length < 2 || towardsEnergy.marks.compromise.ids[0] !== towardsMse.marks.compromise.ids[0]),
      `${towardsEnergy.weights}: ${JSON.stringify(towardsEnergy.marks.compromise)} after ${JSON.stringify(towardsMse.marks.compromise)}`);
    const table = await page.evaluate(() => [...document.querySelectorAll('#front-table tbody tr[data-eval]')].map((tr) => ({
      id: Number(tr.dataset.eval),
      pw: [tr.querySelector('[data-col="pw-mse"]').textContent, tr.querySelector('[data-col="pw-e"]').textContent],
      knee: tr.querySelector('[data-col="knee"]').textContent.includes('knee'),
    })));
    const apiRows = new Map(towardsEnergy.knee.front.map((p) => [p.evaluation_id, p]));
    check('the front table shows each point\'s pseudo-weights and knee flag as the API',
      table.length === apiRows.size && table.every((r) => apiRows.get(r.id)
        && r.pw[0] === apiRows.get(r.id).pseudo_weights[0].toFixed(3) && r.pw[1] === apiRows.get(r.id).pseudo_weights[1].toFixed(3)
        && r.knee === apiRows.get(r.id).knee),
      JSON.stringify(table));
    await page.$eval('#pick-weight', (el) => { el.value = '0.5'; el.dispatchEvent(new Event('input')); });
    // The sensitivity reading: two bars (within clusters, over all designs) per Table III parameter,
    // their lengths the API's numbers.
    const studyApi = await (await fetch(`${url}/api/studies/${studyId}`)).json();
    const pageParams = await page.evaluate(() => JSON.parse(document.getElementById('app').dataset.page).params);
    const sens = await page.evaluate(() => {
      const data = document.getElementById('sensitivity-plot').data ?? [];
      return data.map((t) => ({ name: t.name, y: [...t.y], x: [...t.x] }));
    });
    const within = sens.find((t) => t.name === 'within clusters');
    const apiWithin = new Map((studyApi.sensitivity ?? []).map((r) => [r.parameter, r.within_cluster_std_over_range]));
    const labels = new Map(pageParams.map((p) => [p.label, p.name]));
    const barsMatch = within && within.y.every((label, i) => Math.abs(within.x[i] - apiWithin.get(labels.get(label))) < 1e-12);
    check('the sensitivity view has both bars for the 8 parameters',
      sens.length === 2 && sens.every((t) => t.y.length === 8 && new Set(t.y).size === 8 && t.y.includes('Angle [°]')) && barsMatch,
      JSON.stringify(sens.map((t) => [t.name, t.y.length])));
    // Generation playback: at generation 0 only the initial population (4 flights) is shown.
    await page.$eval('#gen-slider', (el) => { el.value = '0'; el.dispatchEvent(new Event('input')); });
    const gen0 = await paretoCounts(page);
    check('the generation slider shows the initial population alone', gen0.feasible + gen0.infeasible === 4, JSON.stringify(gen0));
    await page.$eval('#gen-slider', (el) => { el.value = el.max; el.dispatchEvent(new Event('input')); });
    await page.screenshot({ path: join(ARTIFACTS, '2-study.png'), fullPage: true });

    // 4. Click a point: the detail panel, the replay and its time series.
    await clickFirstPoint(page, final.feasible > 0);
    await page.waitForSelector('#detail-body:not([hidden])');
    const title = await page.textContent('#detail-title');
    check('clicking a point opens its detail', /Evaluation \d+ · design \d+/.test(title), title);
    await page.waitForFunction(() => document.querySelectorAll('#detail-params tr').length >= 8);
    const paramsText = await page.textContent('#detail-params');
    check('the detail lists the Table III parameters', paramsText.includes('Angle [°]') && paramsText.includes('Foot [mm]'));
    // The picked point's cluster spread: a row per parameter, its std that of the API's representative.
    const spreadRows = await page.evaluate(() => [...document.querySelectorAll('#detail-spread tr')].map((tr) => tr.textContent));
    const cluster = Number((await page.textContent('#detail-cluster')).match(/cluster (\d+)/)?.[1]);
    const repSpread = (studyApi.representatives ?? []).find((r) => r.cluster === cluster)?.spread ?? [];
    const stdsMatch = spreadRows.length === 8 && repSpread.length === 8 && spreadRows.every((row, i) => {
      const std = Number(row.split('±')[1]?.trim().split(' ')[0]);
      return Math.abs(std - repSpread[i].std) <= 5e-3 * Math.max(repSpread[i].std, 1e-9);
    });
    check('the detail shows the spread of the point\'s cluster', stdsMatch, JSON.stringify(spreadRows.slice(0, 2)));
    await page.waitForFunction(() => /^evaluation \d+/.test(document.getElementById('replay-status').textContent),
      null, { timeout: 120000 });
    const tsTraces = await page.evaluate(() => document.getElementById('ts-com').data?.length ?? 0);
    check('the CoM time series has CoM and reference per axis', tsTraces === 6, `${tsTraces} traces`);
    await checkBundleDownload(page, { check, binary, url, studyId, work });
    const canvas = page.locator('#replay-viewer canvas').first();
    await canvas.waitFor();
    await page.waitForTimeout(1500);
    await page.screenshot({ path: join(ARTIFACTS, '3-detail.png'), fullPage: true });
    const withRobot = await canvas.screenshot({ path: join(ARTIFACTS, '3-replay-canvas.png') });
    // Hide the robot (/replay/robot, meshcat's own set_property) and compare: what changes is the robot.
    const setRobotVisible = (visible) => page.evaluate((v) => {
      const viewer = window.jcReplay?.viewer;
      if (!viewer) return false;
      viewer.set_property(['replay', 'robot'], 'visible', v);
      viewer.set_dirty();
      return true;
    }, visible);
    const hidden = await setRobotVisible(false);
    await page.waitForTimeout(500);
    const without = await canvas.screenshot({ path: join(ARTIFACTS, '3-replay-canvas-robot-hidden.png') });
    await setRobotVisible(true);
    const stats = await pixelStats(page, withRobot, without);
    check('the meshcat canvas is not blank', stats.distinct > 50, `${stats.distinct} distinct colours`);
    check('the robot covers part of the canvas', hidden && stats.changed > 0.005 * stats.pixels,
      `${stats.changed} of ${stats.pixels} pixels change when the robot is hidden`);

    // 5. The replay plays on its clock; a pinned point replays with the selected one.
    await page.click('#replay-controls .replay-play');
    await page.waitForTimeout(1500);
    const clock = await page.evaluate(() => ({ t: window.jcReplay.time, d: window.jcReplay.duration }));
    check('the replay plays its flight', clock.t > 0.3 && clock.d > 10, `t ${clock.t.toFixed(2)} s of ${clock.d.toFixed(2)} s`);
    const selectedId = await page.evaluate(() => Number(document.getElementById('detail-title').textContent.match(/Evaluation (\d+)/)[1]));
    await page.click('#pin-point');
    const other = page.locator('#pareto-plot .subplot.xy .scatterlayer .trace:first-of-type path.point, #pareto-plot .subplot.x2y2 .scatterlayer .trace path.point');
    let clickedOther = false;
    for (let i = 0; i < await other.count() && !clickedOther; i += 1) {
      const b = await other.nth(i).boundingBox();
      if (!b) continue;
      await page.mouse.move(b.x + b.width / 2, b.y + b.height / 2);
      await page.waitForTimeout(150);
      await page.mouse.click(b.x + b.width / 2, b.y + b.height / 2);
      await page.waitForTimeout(150);
      const now = await page.textContent('#detail-title');
      clickedOther = !now.includes(`Evaluation ${selectedId} `);
    }
    check('a second point can be selected while one is pinned', clickedOther);
    await page.waitForFunction(() => /with pinned \d+/.test(document.getElementById('replay-status').textContent), null, { timeout: 120000 });
    const pinnedTraces = await page.evaluate(() => document.getElementById('ts-com').data.length);
    check('the pinned flight is drawn with the selected one', pinnedTraces === 9, `${pinnedTraces} CoM traces`);
    await page.waitForTimeout(1000);
    await page.screenshot({ path: join(ARTIFACTS, '4-pinned.png'), fullPage: true });

    // 6. Stop a running study from the list page, check its state, then delete it.
    await page.goto(`${url}/`);
    await fillForm(page, { ...study, population: 4, generations: 40 });
    await Promise.all([page.waitForURL(/\/studies\/\d+$/), page.click('#create-study')]);
    const longId = Number(page.url().match(/\/studies\/(\d+)$/)[1]);
    await page.waitForFunction(() => document.getElementById('pareto-plot')?.data?.[0]?.x?.length
      + document.getElementById('pareto-plot')?.data?.[2]?.x?.length > 0, null, { timeout: 120000 });
    await page.click('#stop-study');
    await page.waitForFunction(() => document.getElementById('state-badge').textContent === 'stopped', null, { timeout: 60000 });
    const api = await (await fetch(`${url}/api/studies/${longId}`)).json();
    check('stopping a running study leaves it stopped', api.state === 'stopped', `state ${api.state}`);
    check('the stopped study kept fewer evaluations than its total',
      api.evaluations_done > 0 && api.evaluations_done < api.evaluations_total,
      `${api.evaluations_done}/${api.evaluations_total}`);
    await page.screenshot({ path: join(ARTIFACTS, '5-stopped.png'), fullPage: true });
    await page.goto(`${url}/`);
    await page.waitForSelector(`#studies tr[data-id="${longId}"]`);
    await page.screenshot({ path: join(ARTIFACTS, '6-list.png'), fullPage: true });
    const listed = await page.textContent(`#studies tr[data-id="${studyId}"] .badge`);
    check('the list shows the first study finished', listed === 'finished', listed);
    // The compare view: tick both studies in the list, open it, one hypervolume curve each.
    await page.check(`#studies tr[data-id="${studyId}"] input[data-compare]`);
    await page.check(`#studies tr[data-id="${longId}"] input[data-compare]`);
    await Promise.all([page.waitForURL(/\/compare\?ids=/), page.click('#compare-selected')]);
    await page.waitForFunction(() => document.getElementById('compare-plot')?.data?.length > 0, null, { timeout: 30000 });
    const curves = await page.evaluate(() => document.getElementById('compare-plot').data.map((t) => t.x.length));
    check('the compare view draws one hypervolume curve per study', curves.length === 2 && curves[0] === 2,
      `${page.url()} ${JSON.stringify(curves)}`);
    const compareRows = await page.$$eval('#compare-studies tbody tr', (rows) => rows.length);
    check('the compare view lists both studies', compareRows === 2, `${compareRows} rows`);
    await page.screenshot({ path: join(ARTIFACTS, '6-compare.png'), fullPage: true });
    await page.goto(`${url}/`);
    await page.waitForSelector(`#studies tr[data-id="${longId}"]`);
    await page.click(`#studies tr[data-id="${longId}"] button[data-action="delete"]`);
    await page.waitForSelector(`#studies tr[data-id="${longId}"]`, { state: 'detached' });
    const gone = await fetch(`${url}/api/studies/${longId}`);
    check('deleting from the list removes the study', gone.status === 404, `GET -> ${gone.status}`);

    // 7. A study of the public URDF (robot `mk3` in the form): its replay holds the model's
    //    own meshes, one scene node per visual, and they cover part of the canvas.
    await page.goto(`${url}/`);
    await page.waitForFunction(() => [...document.querySelectorAll('#f-robot option')].some((o) => o.value === 'mk3'));
    await fillForm(page, { preset: 'paper-50', k: 3, population: 4, generations: 1, design_count: 50, track: 'short' });
    await page.selectOption('#f-robot', 'mk3');
    await Promise.all([page.waitForURL(/\/studies\/\d+$/), page.click('#create-study')]);
    const urdfId = Number(page.url().match(/\/studies\/(\d+)$/)[1]);
    const head = await page.textContent('.study-head');
    check('the study page names the URDF robot', head.includes('model_stl.urdf'), head.replace(/\s+/g, ' ').slice(0, 160));
    await page.waitForFunction(() => document.getElementById('state-badge').textContent === 'finished', null, { timeout: 240000 });
    await page.waitForTimeout(800);
    const urdfCounts = await paretoCounts(page);
    await clickFirstPoint(page, urdfCounts.feasible > 0);
    await page.waitForFunction(() => /^evaluation \d+/.test(document.getElementById('replay-status').textContent),
      null, { timeout: 120000 });
    await page.waitForTimeout(1500);
    const meshNodes = await page.evaluate(() => {
      // meshcat's scene tree: nodes by path segment; the robot's visuals are `.../visual<k>`.
      let n = 0;
      const walk = (node) => {
        for (const [name, child] of Object.entries(node.children ?? {})) {
          if (/^visual\d+$/.test(name) && child.object) n += 1;
          walk(child);
        }
      };
      const robot = window.jcReplay?.viewer?.scene_tree?.find(['replay', 'robot']);
      if (robot) walk(robot);
      return n;
    });
    check('the URDF replay holds one mesh object per visual of the model', meshNodes === 41, `${meshNodes} visual nodes`);
    const urdfCanvas = page.locator('#replay-viewer canvas').first();
    await page.screenshot({ path: join(ARTIFACTS, '7-urdf-detail.png'), fullPage: true });
    const withMeshes = await urdfCanvas.screenshot({ path: join(ARTIFACTS, '7-urdf-replay-canvas.png') });
    const meshesHidden = await setRobotVisible(false);
    await page.waitForTimeout(500);
    const withoutMeshes = await urdfCanvas.screenshot({ path: join(ARTIFACTS, '7-urdf-replay-canvas-hidden.png') });
    await setRobotVisible(true);
    const urdfStats = await pixelStats(page, withMeshes, withoutMeshes);
    check('the CAD meshes cover part of the canvas', meshesHidden && urdfStats.changed > 0.005 * urdfStats.pixels,
      `${urdfStats.changed} of ${urdfStats.pixels} pixels change when the meshes are hidden (study ${urdfId})`);
    // 8. A steady-state study (created over the API as the page's own script would; the form
    //    has no mode field): its page shows the hypervolume of each generation-equivalent.
    const steadyId = await page.evaluate(async () => {
      const r = await fetch('/api/studies', {
        method: 'POST', credentials: 'same-origin', headers: { 'Content-Type': 'application/json' },
        body: JSON.stringify({ preset: 'paper-50', k: 3, population: 4, generations: 1, design_count: 50,
          track: 'short', mode: 'steady-state' }),
      });
      return (await r.json()).id;
    });
    await page.goto(`${url}/studies/${steadyId}`);
    await page.waitForFunction(() => document.getElementById('state-badge').textContent === 'finished', null, { timeout: 240000 });
    await page.waitForTimeout(800);
    const hvX = await page.evaluate(() => document.getElementById('hv-plot')?.data?.[0]?.x ?? []);
    check('a steady-state study page plots a hypervolume per generation-equivalent',
      JSON.stringify(hvX) === JSON.stringify([4, 8]), `x = ${JSON.stringify(hvX)} (study ${steadyId})`);
    await page.screenshot({ path: join(ARTIFACTS, '8-steady-state-study.png'), fullPage: true });
    // 9. A design survey, flown from the command line on a database of its own, on its page:
    // the scatter has a point per feasible flight (representatives marked), the main-effects
    // table a row per parameter.
    const surveyDb = join(work, 'survey.db');
    const surveyRun = await runBinary(['survey', 'run', '--design-count', '12', '--k', '3', '--track', 'short',
      '--db', surveyDb]);
    check('survey run finishes', surveyRun.code === 0 && /survey 1 finished: 12 flights/.test(surveyRun.output),
      surveyRun.output.slice(-500));
    const second = await startServer(surveyDb);
    try {
      await page.goto(`${second.url}/surveys/1`);
      await page.waitForFunction(() => document.querySelectorAll('#effects-table tbody tr').length === 8
        && document.getElementById('survey-plot')?.data?.length === 2);
      const survey = await page.evaluate(async () => {
        const report = await (await fetch('/api/surveys/1')).json();
        const traces = document.getElementById('survey-plot').data;
        return {
          feasible: report.statistics.feasible,
          feasibleReps: report.flights.filter((f) => f.representative && f.objectives).length,
          points: traces.reduce((n, t) => n + t.x.length, 0),
          reps: traces[1].x.length,
          parameters: [...document.querySelectorAll('#effects-table tbody tr')].map((r) => r.dataset.parameter),
          clusters: document.querySelectorAll('#clusters-table tbody tr').length,
          variance: document.querySelectorAll('#variance-table tbody tr').length,
        };
      });
      check('the survey scatter has a point per feasible flight', survey.points === survey.feasible && survey.feasible > 0,
        JSON.stringify(survey));
      check('the survey marks the representatives', survey.reps === survey.feasibleReps && survey.reps > 0,
        JSON.stringify(survey));
      check('the main-effects table has the 8 parameters', survey.parameters.length === 8
        && survey.parameters[0] === 'jet_angle_deg', JSON.stringify(survey.parameters));
      check('the survey page lists 3 clusters and 4 variance fractions', survey.clusters === 3 && survey.variance === 4,
        JSON.stringify(survey));
      await page.screenshot({ path: join(ARTIFACTS, '9-survey.png'), fullPage: true });
    } finally {
      await stopServer(second.child);
    }
    check('no script errors on the pages', errors.length === 0, errors.join(' | '));
  } finally {
    await context?.close().catch(() => {});
    await stopServer(child);
    rmSync(work, { recursive: true, force: true });
  }
}

await runChecked(run, { timeoutMs: TOTAL_TIMEOUT_MS, check, summary, success, server: () => server });
