// A robust study's evaluation in the detail panel (docs/api.md, `Evaluation`): the statistic
// and set above its per-scenario table (GET …/evaluations/{eid}), each row with a button that
// replays that scenario through the replay API's `scenario=K` (the study's set, N and seed).
import { api, esc, fmtNum } from './api.js';
import { drawQuery } from './stress.js';

const $ = (id) => document.getElementById(id);

/** A stored statistic (`mean`, `cvar:ALPHA`, `worst`) in words. */
export function statisticName(statistic) {
  const cvar = /^cvar:(.+)$/.exec(statistic ?? '');
  if (cvar) return `CVaR at α = ${cvar[1]} (mean of the ⌈α·n⌉ largest)`;
  return statistic === 'worst' ? 'worst (largest value)' : String(statistic);
}

/**
 * The name this server offers a study's set by: the one with the stored set's hash (a study
 * made on the command line may name a file, which the API never reads), or null.
 */
function serverSetName(robust, sets) {
  return sets.find((s) => s.hash === robust.set_sha256)?.name ?? null;
}

/** Full-precision number for a data attribute (empty for none): what the browser test compares. */
const exact = (v) => (Number.isFinite(v) ? String(v) : '');

/** One scenario's row; `replayable` says whether the server can fly it again. */
function scenarioRow(s, replayable) {
  const [mse, energy] = s.objectives ?? [null, null];
  return `<tr data-scenario="${s.scenario}" data-feasible="${s.feasible}" data-mse="${exact(mse)}" data-energy="${exact(energy)}" data-violation="${exact(s.violation)}">
    <td class="num">${s.scenario}</td>
    <td>${s.feasible ? 'flew' : '<strong>failed</strong>'}</td>
    <td class="num">${fmtNum(mse)}</td><td class="num">${fmtNum(energy)}</td>
    <td class="num">${fmtNum(s.violation)}</td>
    <td class="reason" title="${esc(s.failure_reason ?? '')}">${esc(s.failure_reason ?? '–')}</td>
    <td><button type="button" class="small" data-replay="${s.scenario}"${replayable ? '' : ' disabled'}>Replay</button></td>
  </tr>`;
}

/**
 * The robust box of the detail panel. `onReplay(query, k)` replays scenario k of the draw that
 * `query` names beside the evaluation's nominal flight.
 */
export function createRobustBox({ studyId, onReplay }) {
  let sets = null;
  let seq = 0;
  let query = null;

  async function serverSets() {
    if (!sets) sets = api('GET', '/api/flight-options').then((o) => o.scenario_sets ?? []);
    return sets;
  }

  $('robust-table').addEventListener('click', (ev) => {
    const button = ev.target.closest('button[data-replay]');
    if (button && query) onReplay(query, Number(button.dataset.replay));
  });

  return {
    /** Shows evaluation `e` of `study` (hidden for a nominal study). */
    async show(e, study) {
      const robust = study?.config?.robust;
      const box = $('robust-box');
      const mine = ++seq;
      box.hidden = !robust;
      delete box.dataset.evaluation;
      if (!robust) return;
      const summary = $('robust-summary');
      const body = $('robust-table').querySelector('tbody');
      summary.textContent = `${statisticName(robust.statistic)} of each objective over ${robust.scenario_count} scenarios`
        + ` of set ${robust.scenarios} (sha256 ${robust.set_sha256.slice(0, 12)}…), scenario seed ${robust.scenario_seed},`
        + ` max failure ${robust.max_failure}`;
      body.innerHTML = '<tr class="empty"><td colspan="7">loading the scenarios…</td></tr>';
      try {
        const [full, offered] = await Promise.all([
          api('GET', `/api/studies/${studyId}/evaluations/${e.evaluation_id}`), serverSets().catch(() => []),
        ]);
        if (mine !== seq) return;
        const name = serverSetName(robust, offered);
        query = name ? drawQuery({ scenarios: name, count: robust.scenario_count, seed: robust.scenario_seed }) : null;
        const scenarios = full.scenarios ?? [];
        const failed = scenarios.filter((s) => !s.feasible).length;
        $('robust-note').textContent = `${scenarios.length - failed} flew, ${failed} failed`
          + (name ? '' : ' · replay unavailable: this server offers no set with the study\'s hash (serve --scenarios NAME=FILE)');
        body.innerHTML = scenarios.map((s) => scenarioRow(s, Boolean(name))).join('')
          || '<tr class="empty"><td colspan="7">no scenario flown (the design could not start)</td></tr>';
        box.dataset.evaluation = String(e.evaluation_id);
      } catch (err) {
        if (mine === seq) body.innerHTML = `<tr class="empty"><td colspan="7">Could not load the scenarios: ${esc(err.message)}</td></tr>`;
      }
    },
  };
}
