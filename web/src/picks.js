// Decision support on the study page: the server's picks on the study's front
// (GET /api/studies/{id}/pick, the answer `jetcodesign study pick --json` prints), refetched when
// the front or the weight slider changes. Nothing is computed here, so the page, the API and the
// command line agree by construction.
import { api } from './api.js';

/** The slider value (weight on MSE_total, 0–1) as the `weights` parameter, two decimals each. */
export function weightsParam(w) {
  return `${w.toFixed(2)},${(1 - w).toFixed(2)}`;
}

/**
 * Keeps the three picks of one study current. `update(frontIds, weights)` asks for them when the
 * front (its evaluation ids) or the weights changed; `onChange` runs when new answers arrived.
 * `current(frontIds)` is {knee, compromise, pseudo} (reports of the three methods) when they
 * were made on that very front with the slider's weights, else null.
 */
export function createPicks(studyId, onChange) {
  let asked = null;
  let answered = null;
  let timer = null;
  let sequence = 0;

  async function fetchAll(frontKey, weights) {
    const mine = ++sequence;
    const base = `/api/studies/${studyId}/pick?method=`;
    try {
      const [knee, compromise, pseudo] = await Promise.all([
        api('GET', `${base}knee`),
        api('GET', `${base}compromise&weights=${weights}`),
        api('GET', `${base}pseudo-weights&weights=${weights}`),
      ]);
      if (mine !== sequence) return; // a newer question is under way
      answered = { frontKey, weights, knee, compromise, pseudo, error: null };
    } catch (e) {
      if (mine !== sequence) return;
      answered = { frontKey, weights, error: e.message };
    }
    onChange();
  }

  return {
    update(frontIds, weights) {
      const frontKey = keyOf(frontIds);
      if (asked && asked.frontKey === frontKey && asked.weights === weights) return;
      asked = { frontKey, weights };
      clearTimeout(timer);
      // Slider drags and streaming evaluations come in bursts: ask once they settle.
      timer = setTimeout(() => fetchAll(frontKey, weights), 150);
    },
    current(frontIds) {
      const frontKey = keyOf(frontIds);
      if (!answered || answered.error || !asked || answered.weights !== asked.weights) return null;
      // The server's front must be the one drawn (it may be a step ahead while events arrive).
      const served = keyOf(answered.knee.front.map((p) => p.evaluation_id));
      return served === frontKey ? answered : null;
    },
    error() {
      return answered?.error ?? null;
    },
  };
}

/** A front's identity: its evaluation ids, whatever order equal points were sorted in. */
function keyOf(ids) {
  return [...ids].sort((a, b) => a - b).join(',');
}

/** The front rows of a pick report by evaluation id (pseudo-weights, trade-off, knee flag). */
export function rowsById(report) {
  return new Map((report?.front ?? []).map((p) => [p.evaluation_id, p]));
}
