// Studies list page: the table (refreshed every 2 s; a campaign's studies grouped under it), its
// actions, and the new-study form (the survey and campaign forms have scripts of their own).
import { api, ApiError, esc, fmtDuration, fmtNum, fmtTime, pageData } from './api.js';
import { fieldErrors, fillTracks, putNumbers, submitTo } from './forms.js';

const REFRESH_MS = 2000;
const page = pageData();
const tbody = document.querySelector('#studies tbody');
const listError = document.getElementById('list-error');
const refreshStatus = document.getElementById('refresh-status');
const form = document.getElementById('new-study');
const formError = document.getElementById('form-error');

// ---- table -------------------------------------------------------------------------------

let lastJson = '';
/** Ids with an action in flight, so a refresh does not re-enable their buttons early. */
const busy = new Set();
/** Ids ticked for the compare view (kept across refreshes). */
const picked = new Set();
const compareLink = document.getElementById('compare-selected');

function updateCompareLink() {
  const ids = [...picked].sort((a, b) => a - b);
  compareLink.href = `/compare?ids=${ids.join(',')}`;
  compareLink.classList.toggle('disabled', ids.length === 0);
  compareLink.textContent = ids.length === 0 ? 'Compare selected' : `Compare ${ids.length} selected`;
}

/** "generation g of G · n/N evaluations · ETA" of one study. */
function progressCell(s) {
  const total = s.evaluations_total || 0;
  const done = s.evaluations_done || 0;
  const pct = total > 0 ? Math.min(100, (100 * done) / total) : 0;
  const started = s.generation_done !== null && s.generation_done !== undefined;
  const eta = s.state === 'running' && s.eta_s !== null && s.eta_s !== undefined
    ? ` · ETA ${fmtDuration(s.eta_s)}` : '';
  return `<div class="progress" title="${pct.toFixed(0)} %"><div class="progress-bar" style="width:${pct}%"></div></div>
    <span class="muted">${started ? `generation ${s.generation_done} of ${s.generations}` : 'no generation closed'} · ${done}/${total} evaluations${eta}</span>`;
}

function actionsCell(s) {
  const dis = busy.has(s.id) ? ' disabled' : '';
  const canStop = s.state === 'running' || s.state === 'queued';
  // A held study (left running or queued, its robot files changed) resumes once they are back.
  const canResume = s.state === 'stopped' || s.state === 'failed' || Boolean(s.held);
  return `<div class="actions">
    <button class="small" data-action="stop" data-id="${s.id}"${canStop ? dis : ' disabled'}>Stop</button>
    <button class="small" data-action="resume" data-id="${s.id}"${canResume ? dis : ' disabled'}>Resume</button>
    <a class="button small" href="/api/studies/${s.id}/export?format=csv" download>CSV</a>
    <a class="button small" href="/api/studies/${s.id}/export?format=json" download>JSON</a>
    <button class="small danger" data-action="delete" data-id="${s.id}"${dis}>Delete</button>
    <label class="small compare-pick" title="compare against one reference point"><input type="checkbox" data-compare="${s.id}"${picked.has(s.id) ? ' checked' : ''}> compare</label>
  </div>`;
}

/** The head row of a campaign's group: its name (the link to its compare view), state and size. */
function campaignRow(c, members) {
  const counts = {};
  for (const s of members) counts[s.state] = (counts[s.state] ?? 0) + 1;
  const states = Object.entries(counts).map(([state, n]) => `${n} ${state}`).join(', ');
  return `
    <tr class="campaign-row" data-campaign="${c.id}" data-state="${esc(c.state)}">
      <td class="num">C${c.id}</td>
      <td colspan="7"><span class="muted small">campaign</span> <a href="/campaigns/${c.id}" title="${esc(c.name)}">${esc(c.name)}</a>
        <span class="badge ${esc(c.state)}">${esc(c.state)}</span>
        <span class="muted small">${members.length} studies (${esc(states)}) · presets ${esc(c.presets.join(', '))} × seeds ${esc(c.seeds.join(', '))} · design seed ${c.design_seed}</span></td>
    </tr>`;
}

/**
 * The rows in list order, newest first (that is the one a user just started): a campaign's
 * studies follow its head row, placed by its newest study; a study in several campaigns is
 * grouped under the first.
 */
function orderedRows(studies, campaigns) {
  const byId = new Map(studies.map((s) => [s.id, s]));
  const grouped = new Set();
  const entries = [];
  for (const c of campaigns) {
    const members = c.study_ids.filter((id) => byId.has(id) && !grouped.has(id)).map((id) => byId.get(id));
    if (members.length === 0) continue;
    for (const s of members) grouped.add(s.id);
    entries.push({ key: Math.max(...members.map((s) => s.id)), rows: [campaignRow(c, members), ...members.map((s) => studyRow(s, c.id))] });
  }
  for (const s of studies) {
    if (!grouped.has(s.id)) entries.push({ key: s.id, rows: [studyRow(s, null)] });
  }
  return entries.sort((a, b) => b.key - a.key).flatMap((e) => e.rows);
}

function render(studies, campaigns) {
  if (studies.length === 0) {
    tbody.innerHTML = '<tr class="empty"><td colspan="8">No studies yet: start one with a form.</td></tr>';
    return;
  }
  tbody.innerHTML = orderedRows(studies, campaigns).join('');
}

/** One study's row; `campaign` is the id of the campaign it is grouped under, or null. */
function studyRow(s, campaign) {
  return `
    <tr data-id="${s.id}" data-state="${esc(s.state)}"${campaign === null ? '' : ` class="in-campaign" data-in-campaign="${campaign}"`}>
      <td class="num">${s.id}</td>
      <td class="name"><a href="${s.preset === 'survey' ? '/surveys/' : '/studies/'}${s.id}" title="${esc(s.name)}">${esc(s.name)}</a>
        ${s.error ? `<div class="field-error" title="${esc(s.error)}">${esc(s.error)}</div>` : ''}
        ${s.held ? `<div class="field-error held" title="${esc(s.held)}">${esc(s.held)}</div>` : ''}
        ${s.note ? `<div class="muted small note" title="${esc(s.note)}">${esc(s.note)}</div>` : ''}</td>
      <td class="preset"><div>${esc(s.preset)}</div><div class="muted small">${[s.k ? `K=${s.k}` : '', s.track ? esc(s.track) : ''].filter(Boolean).join(' · ')}</div>
        <div class="muted small robot" title="${esc(s.robot)}">${esc(s.robot.split(' (sha256')[0].split('/').pop())}</div></td>
      <td><span class="badge ${esc(s.state)}">${esc(s.state)}</span>${
  s.state === 'queued' && Number.isInteger(s.queue_position) ? `<span class="muted small state-note">#${s.queue_position + 1} in queue</span>` : ''}${
  s.stop_requested && s.state === 'running' ? '<span class="muted small state-note">stopping…</span>' : ''}${
  s.finish_reason ? `<span class="muted small state-note stalled" title="${esc(s.finish_reason)}">stalled: finished early</span>` : ''}</td>
      <td class="progress-cell">${progressCell(s)}</td>
      <td class="num">${fmtNum(s.hypervolume)}</td>
      <td class="created">${esc(fmtTime(s.created_at))}</td>
      <td>${actionsCell(s)}</td>
    </tr>`;
}

async function refresh() {
  try {
    const [studies, campaigns] = await Promise.all([api('GET', '/api/studies'), api('GET', '/api/campaigns')]);
    listError.hidden = true;
    const json = JSON.stringify([studies, campaigns]) + [...busy].join(',');
    if (json !== lastJson) {
      lastJson = json;
      render(studies, campaigns);
    }
    refreshStatus.textContent = `updated ${new Date().toLocaleTimeString()}`;
  } catch (e) {
    listError.textContent = `Could not load the studies: ${e.message}`;
    listError.hidden = false;
  }
}

async function act(action, id) {
  const row = tbody.querySelector(`tr[data-id="${id}"]`);
  const name = row?.querySelector('.name a')?.textContent ?? `#${id}`;
  if (action === 'delete'
      && !confirm(`Delete study ${id} (“${name}”) and all its evaluations? This cannot be undone.`)) {
    return;
  }
  busy.add(id);
  lastJson = '';
  try {
    if (action === 'delete') await api('DELETE', `/api/studies/${id}`);
    else await api('POST', `/api/studies/${id}/${action}`);
    listError.hidden = true;
  } catch (e) {
    listError.textContent = `Could not ${action} study ${id}: ${e.message}`;
    listError.hidden = false;
  } finally {
    busy.delete(id);
    lastJson = '';
    await refresh();
  }
}

tbody.addEventListener('change', (ev) => {
  const box = ev.target.closest('input[data-compare]');
  if (!box) return;
  const id = Number(box.dataset.compare);
  if (box.checked) picked.add(id); else picked.delete(id);
  updateCompareLink();
});
updateCompareLink();

tbody.addEventListener('click', (ev) => {
  const button = ev.target.closest('button[data-action]');
  if (button) act(button.dataset.action, Number(button.dataset.id));
});

// ---- new-study form -------------------------------------------------------------------------

const NUMBER_FIELDS = ['k', 'population', 'generations', 'design_count', 'seed', 'design_seed', 'mpc_period_ms'];
const presetSelect = form.elements.preset;
const trackSelect = form.elements.track;

for (const p of page.presets) presetSelect.add(new Option(`${p.name} (K=${p.k})`, p.name));
fillTracks(trackSelect, page);

/** The preset's values become the placeholders, so an empty field visibly means "the preset's". */
function showPresetDefaults() {
  const p = page.presets.find((x) => x.name === presetSelect.value);
  form.elements.k.placeholder = p.k;
  form.elements.population.placeholder = p.population;
  form.elements.generations.placeholder = p.generations;
  form.elements.design_count.placeholder = page.defaults.design_count;
  form.elements.seed.placeholder = page.defaults.seed;
  form.elements.design_seed.placeholder = 'the seed';
  form.elements.mpc_period_ms.placeholder = page.defaults.mpc_period_ms;
  form.elements.name.placeholder = `${p.name} seed … on ${trackSelect.value}`;
}
presetSelect.addEventListener('change', showPresetDefaults);
trackSelect.addEventListener('change', showPresetDefaults);
showPresetDefaults();

const errors = fieldErrors(form, formError);

/** The request body: only the fields the user filled in; numbers must be numbers. */
function body() {
  const out = { preset: presetSelect.value, track: trackSelect.value, robot: form.elements.robot.value };
  const name = form.elements.name.value.trim();
  if (name) out.name = name;
  // "G:TOL" as typed; the server checks it and names the field on an error.
  const stall = form.elements.stop_when_stalled.value.trim();
  if (stall) out.stop_when_stalled = stall;
  putNumbers(form, NUMBER_FIELDS, out);
  out.jet_plant = form.elements.jet_plant.value;
  out.mpc_model = form.elements.mpc_model.value;
  if (out.jet_plant === 'lab-nn') out.jet_nn = form.elements.jet_nn.value;
  if (form.elements.executor?.value === 'slurm') Object.assign(out, slurmBody());
  if (robustBox.checked) Object.assign(out, robustBody());
  return out;
}

// ---- robust objectives (docs/optimization.md, "Robust objectives") -------------------------

const robustBox = document.getElementById('f-robust');
const ROBUST_NUMBER_FIELDS = ['scenario_count', 'scenario_seed', 'max_failure'];

/**
 * The robust keys of the request body: the set, the statistic (`cvar:ALPHA` with the α typed)
 * and the numbers filled in. The server checks every value and names the key of a bad one
 * (an α out of range is reported under the statistic, the key `robust`).
 */
function robustBody() {
  const statistic = form.elements.robust.value;
  let robust = statistic;
  if (statistic === 'cvar') {
    const alpha = form.elements.cvar_alpha.value.trim();
    if (alpha === '' || !Number.isFinite(Number(alpha))) throw new ApiError(0, 'CVaR needs its α, a number in (0, 1]', 'robust');
    robust = `cvar:${alpha}`;
  }
  return putNumbers(form, ROBUST_NUMBER_FIELDS, { robust, scenarios: form.elements.scenarios.value });
}

function showRobustFields() {
  document.getElementById('robust-fields').hidden = !robustBox.checked;
  document.getElementById('cvar-alpha-field').hidden = form.elements.robust.value !== 'cvar';
}
robustBox.addEventListener('change', showRobustFields);
form.elements.robust.addEventListener('change', showRobustFields);
// An edited α clears the message under the statistic, as editing a field clears its own.
form.elements.cvar_alpha.addEventListener('input', () => {
  form.querySelector('.field-error[data-for="robust"]').textContent = '';
});
showRobustFields();

// ---- executor (offered when the server can submit to Slurm) --------------------------------

const SLURM_NUMBER_FIELDS = ['slurm_chunk', 'slurm_cpus_per_task'];

/** The Slurm keys of the request body: only the fields filled in. */
function slurmBody() {
  const out = { executor: 'slurm' };
  for (const key of ['slurm_partition', 'slurm_extra']) {
    const v = form.elements[key].value.trim();
    if (v) out[key] = v;
  }
  for (const key of SLURM_NUMBER_FIELDS) {
    const raw = form.elements[key].value.trim();
    if (raw === '') continue;
    const n = Number(raw);
    if (!Number.isInteger(n)) throw new ApiError(0, 'must be a whole number', key);
    out[key] = n;
  }
  return out;
}

form.elements.executor.addEventListener('change', () => {
  document.getElementById('slurm-fields').hidden = form.elements.executor.value !== 'slurm';
});

// The robots the server offers, by name (the built-in always).
api('GET', '/api/robots').then((robots) => {
  form.elements.robot.innerHTML = robots
    .map((r) => `<option value="${esc(r.name)}" title="${esc(r.source)}"${r.name === 'builtin' ? ' selected' : ''}>${esc(r.name)}${r.meshes ? ` (${r.meshes} meshes)` : ''}</option>`)
    .join('');
}).catch(() => {});

// The plant jets and MPC models the server offers; lab-nn only with a network (serve --jet-nn).
api('GET', '/api/flight-options').then((choices) => {
  const options = (names) => names.map((n, i) => `<option value="${esc(n)}"${i === 0 ? ' selected' : ''}>${esc(n)}</option>`).join('');
  form.elements.jet_plant.innerHTML = options(choices.jet_plants);
  form.elements.mpc_model.innerHTML = options(choices.mpc_models);
  // The scenario sets a robust study may fly (the built-in lab first, then serve --scenarios).
  const sets = choices.scenario_sets ?? [];
  if (sets.length) {
    form.elements.scenarios.innerHTML = sets
      .map((s) => `<option value="${esc(s.name)}" title="${esc(s.description)}${s.uses_jet_nn ? ' (flies the server\'s jet network)' : ''}"${s.name === 'lab' ? ' selected' : ''}>${esc(s.name)}</option>`)
      .join('');
  }
  form.elements.jet_nn.innerHTML = choices.jet_networks
    .map((n, i) => `<option value="${esc(n.name)}" title="${esc(n.path)}"${i === 0 ? ' selected' : ''}>${esc(n.name)}</option>`)
    .join('');
}).catch(() => {});

form.elements.jet_plant.addEventListener('change', () => {
  document.getElementById('jet-nn-field').hidden = form.elements.jet_plant.value !== 'lab-nn';
});

api('GET', '/api/executors').then((ex) => {
  if (!ex.slurm_available) return;
  form.elements.slurm_chunk.placeholder = ex.slurm_defaults.chunk;
  form.elements.slurm_cpus_per_task.placeholder = ex.slurm_defaults.cpus_per_task;
  document.getElementById('executor-fields').hidden = false;
}).catch(() => {});

submitTo(form, errors, document.getElementById('create-study'), '/api/studies', body, (created) => `/studies/${created.id}`);

refresh();
setInterval(refresh, REFRESH_MS);
