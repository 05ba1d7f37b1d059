// Browser test of the dashboard's survey and campaign forms: a real `jetcodesign serve` on a
// fresh database, driven by Debian's Chromium (headless, through playwright-core).
//
//   node tests/browser/forms.mjs PATH/TO/jetcodesign
//
// Run by tests/it/browser.rs. Each form shows the server's validation message under its field;
// a survey of 12 designs started from its form runs to the end and its page shows its 12
// flights; a 2 × 2 campaign of the smallest studies the form allows runs its 4 studies to the
// end, its compare view lists the 4 finished studies, again after a reload, and the studies
// list groups them under the campaign. Screenshots go to artifacts/browser-forms/. The last
// line is "N passed, N failed"; the exit code is non-zero on any failure.
import { mkdirSync, mkdtempSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';

import { CHROMIUM, CHROMIUM_ARGS, checks, chromium, repo, runChecked, startServer, stopServer } from './harness.mjs';

const ARTIFACTS = join(repo, 'artifacts', 'browser-forms');
const TOTAL_TIMEOUT_MS = 9 * 60 * 1000;
const RUN_TIMEOUT_MS = 300000;

const binary = process.argv[2];
if (!binary) {
  console.error('usage: node tests/browser/forms.mjs PATH/TO/jetcodesign');
  process.exit(2);
}

const { check, summary, success } = checks();
let server = null;

/** Fills the fields `values` (name → text) of the form `form`. */
async function fill(page, form, values) {
  for (const [name, value] of Object.entries(values)) {
    const selector = `#${form} [name="${name}"]`;
    if (await page.$eval(selector, (el) => el.tagName === 'SELECT')) await page.selectOption(selector, String(value));
    else await page.fill(selector, String(value));
  }
}

/** Submits `form` and waits for the message under its field `field`; returns the message. */
async function fieldError(page, form, button, field) {
  await page.click(button);
  const selector = `#${form} .field-error[data-for="${field}"]`;
  await page.waitForFunction((s) => document.querySelector(s).textContent !== '', selector);
  return page.textContent(selector);
}

/** The campaign's compare view as drawn: its study rows (id, state) and curves (points each). */
async function compareView(page) {
  return page.evaluate(() => ({
    rows: [...document.querySelectorAll('#compare-studies tbody tr')].map((r) => ({
      id: Number(r.dataset.id), state: r.querySelector('.badge')?.textContent,
    })),
    curves: (document.getElementById('compare-plot').data ?? []).map((t) => t.x.length),
    settings: document.getElementById('campaign-settings').textContent,
  }));
}

/** Waits until the compare view shows `n` studies, every one finished. */
async function waitForFinishedCampaign(page, n, timeout) {
  await page.waitForFunction((count) => {
    const rows = [...document.querySelectorAll('#compare-studies tbody tr')];
    return rows.length === count && rows.every((r) => r.querySelector('.badge')?.textContent === 'finished')
      && document.getElementById('compare-plot')?.data?.length === count;
  }, n, { timeout });
}

async function run() {
  rmSync(ARTIFACTS, { recursive: true, force: true });
  mkdirSync(ARTIFACTS, { recursive: true });
  const work = mkdtempSync(join(tmpdir(), 'jc-browser-forms-'));
  const { child, url } = await startServer(binary, join(work, 'studies.db'));
  server = child;
  let context;
  try {
    context = await chromium.launchPersistentContext(join(work, 'profile'), {
      executablePath: CHROMIUM, headless: true, args: CHROMIUM_ARGS, viewport: { width: 1600, height: 1100 },
    });
    const page = context.pages()[0] ?? await context.newPage();
    const errors = [];
    page.on('pageerror', (e) => errors.push(e.message));
    // The validation steps answer 422 on purpose; any other console error counts.
    page.on('console', (m) => {
      if (m.type() === 'error' && !/status of 422/.test(m.text())) errors.push(m.text());
    });
    page.setDefaultTimeout(30000);
    const apiGet = async (path) => (await fetch(`${url}${path}`)).json();

    // 1. The survey form: the server's message under the weights, then a survey of 12 designs.
    await page.goto(`${url}/`);
    await page.waitForSelector('#studies tbody tr');
    await fill(page, 'new-survey', { design_count: 12, k: 3, track: 'short', weights: '1,2' });
    const weightsError = await fieldError(page, 'new-survey', '#create-survey', 'weights');
    check('a survey with 2 weights is refused under the weights field', /expected 8 comma-separated multipliers, got 2/.test(weightsError),
      JSON.stringify(weightsError));
    await fill(page, 'new-survey', { weights: '' });
    await Promise.all([page.waitForURL(/\/surveys\/\d+$/), page.click('#create-survey')]);
    const surveyId = Number(page.url().match(/\/surveys\/(\d+)$/)[1]);
    await page.waitForFunction(() => document.getElementById('state-badge').textContent === 'finished', null,
      { timeout: RUN_TIMEOUT_MS });
    // The statistics are refetched a few seconds after the last flight: wait for the tables
    // to count all 12.
    await page.waitForFunction(() => document.querySelectorAll('#effects-table tbody tr').length === 8
      && /^12\/12 designs flown/.test(document.getElementById('progress-text').textContent)
      && [...document.querySelectorAll('#clusters-table tbody tr')]
        .reduce((n, r) => n + Number(r.children[3].textContent), 0) === 12);
    await page.waitForTimeout(500);
    const report = await apiGet(`/api/surveys/${surveyId}`);
    const survey = await page.evaluate(() => ({
      progress: document.getElementById('progress-text').textContent,
      points: (document.getElementById('survey-plot').data ?? []).reduce((n, t) => n + t.x.length, 0),
      clusters: document.querySelectorAll('#clusters-table tbody tr').length,
      flown: [...document.querySelectorAll('#clusters-table tbody tr')]
        .reduce((n, r) => n + Number(r.children[3].textContent), 0),
    }));
    check('the survey started from the form flies its 12 designs', report.state === 'finished'
      && report.statistics.flown === 12 && report.flights.length === 12 && report.design_count === 12 && report.k === 3,
      `${report.state}, ${report.statistics.flown} flown, ${report.flights.length} flights`);
    check('its page shows 12 of 12 flown, a point per feasible flight and 3 clusters summing to 12',
      survey.progress.startsWith('12/12 designs flown') && survey.points === report.statistics.feasible
        && survey.clusters === 3 && survey.flown === 12, JSON.stringify(survey));
    await page.screenshot({ path: join(ARTIFACTS, '1-survey.png'), fullPage: true });

    // 2. The campaign form: no preset (the server's message), a seed that is no number (the
    //    form's), then 2 presets × 2 seeds of the smallest studies the form allows.
    await page.goto(`${url}/`);
    await page.waitForSelector('#new-campaign input[name="presets"]');
    await fill(page, 'new-campaign', {
      seeds: '1,2', k: 3, design_count: 50, population: 4, generations: 1, track: 'short',
    });
    const presetsError = await fieldError(page, 'new-campaign', '#create-campaign', 'presets');
    check('a campaign without a preset is refused under the presets field', /at least one preset/.test(presetsError),
      JSON.stringify(presetsError));
    await page.check('#new-campaign input[name="presets"][value="paper-50"]');
    await page.check('#new-campaign input[name="presets"][value="paper-100"]');
    await fill(page, 'new-campaign', { seeds: '1,two' });
    const seedsError = await fieldError(page, 'new-campaign', '#create-campaign', 'seeds');
    check('a seed that is not a number is refused under the seeds field', /'two'/.test(seedsError), JSON.stringify(seedsError));
    await fill(page, 'new-campaign', { seeds: '1,2', population: 5 });
    const populationError = await fieldError(page, 'new-campaign', '#create-campaign', 'population');
    check('an odd population is refused under the population field', /even/.test(populationError), JSON.stringify(populationError));
    await fill(page, 'new-campaign', { population: 4 });
    await Promise.all([page.waitForURL(/\/campaigns\/\d+$/), page.click('#create-campaign')]);
    const campaignUrl = page.url();
    const campaignId = Number(campaignUrl.match(/\/campaigns\/(\d+)$/)[1]);
    const created = await apiGet(`/api/campaigns/${campaignId}`);
    check('the campaign holds 4 studies, preset-major', created.study_ids.length === 4
      && JSON.stringify(created.studies.map((s) => [s.preset, s.seed]))
        === JSON.stringify([['paper-50', 1], ['paper-50', 2], ['paper-100', 1], ['paper-100', 2]]),
      JSON.stringify(created.studies.map((s) => [s.id, s.preset, s.seed, s.state])));

    // 3. Its compare view follows the studies until all 4 have finished.
    await waitForFinishedCampaign(page, 4, RUN_TIMEOUT_MS);
    const view = await compareView(page);
    const finished = await apiGet(`/api/campaigns/${campaignId}`);
    check('the campaign finishes its 4 studies of 8 evaluations', finished.state === 'finished'
      && finished.studies.every((s) => s.state === 'finished' && s.evaluations_done === 8),
      JSON.stringify(finished.studies.map((s) => [s.id, s.state, s.evaluations_done])));
    check('its compare view lists the 4 finished studies with 2 closed generations each',
      JSON.stringify(view.rows.map((r) => r.id)) === JSON.stringify(created.study_ids)
        && view.curves.length === 4 && view.curves.every((n) => n === 2),
      JSON.stringify(view));
    check('it names the campaign\'s presets, seeds and 4 finished studies',
      /paper-50, paper-100 × seeds 1, 2 on design seed 1/.test(view.settings) && /4 of 4 studies, 4 finished/.test(view.settings),
      view.settings);
    await page.screenshot({ path: join(ARTIFACTS, '2-campaign.png'), fullPage: true });

    // 4. A reload rebuilds the same view from the stored campaign.
    await page.reload();
    await waitForFinishedCampaign(page, 4, 30000);
    const reloaded = await compareView(page);
    check('after a reload the compare view shows the same 4 finished studies',
      page.url() === campaignUrl && JSON.stringify(reloaded.rows) === JSON.stringify(view.rows)
        && JSON.stringify(reloaded.curves) === JSON.stringify(view.curves),
      JSON.stringify(reloaded));
    await page.screenshot({ path: join(ARTIFACTS, '3-campaign-reloaded.png'), fullPage: true });

    // 5. The studies list groups the campaign's studies under its row; the survey stands alone.
    await page.goto(`${url}/`);
    await page.waitForSelector(`#studies tr.campaign-row[data-campaign="${campaignId}"]`);
    const list = await page.evaluate((cid) => {
      const rows = [...document.querySelectorAll('#studies tbody tr')];
      const head = rows.findIndex((r) => r.dataset.campaign === String(cid));
      return {
        head: rows[head].querySelector('.badge').textContent,
        following: rows.slice(head + 1, head + 5).map((r) => [Number(r.dataset.id), r.dataset.inCampaign ?? null]),
        grouped: rows.filter((r) => r.dataset.inCampaign === String(cid)).length,
        loose: rows.filter((r) => r.dataset.id && !r.dataset.inCampaign).map((r) => Number(r.dataset.id)),
      };
    }, campaignId);
    check('the list groups the 4 studies under the finished campaign, the survey apart',
      list.head === 'finished' && list.grouped === 4
        && JSON.stringify(list.following) === JSON.stringify(created.study_ids.map((id) => [id, String(campaignId)]))
        && JSON.stringify(list.loose) === JSON.stringify([surveyId]),
      JSON.stringify(list));
    await page.screenshot({ path: join(ARTIFACTS, '4-list.png'), fullPage: true });
    check('no script errors on the pages', errors.length === 0, errors.join(' | '));
  } finally {
    await context?.close().catch(() => {});
    await stopServer(child);
    rmSync(work, { recursive: true, force: true });
  }
}

await runChecked(run, { timeoutMs: TOTAL_TIMEOUT_MS, check, summary, success, server: () => server });
