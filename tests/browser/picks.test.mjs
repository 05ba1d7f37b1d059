// Unit tests of the study page's pick bookkeeping (web/src/picks.js) against a stubbed API:
// node --test tests/browser/picks.test.mjs
import assert from 'node:assert/strict';
import { test } from 'node:test';

import { createPicks, rowsById, weightsParam } from '../../web/src/picks.js';

/** A pick report of `method` on a front of these evaluation ids, the first one picked. */
function report(method, ids, weights) {
  return {
    method, weights,
    front: ids.map((id, i) => ({ evaluation_id: id, pseudo_weights: [1 - i / 2, i / 2], knee: i === 1, picked: i === 0 })),
    picked: [{ evaluation_id: ids[0] }],
  };
}

/** Stubs fetch with a server whose front is `serverIds`; records the URLs asked for. */
function stubServer(serverIds) {
  const asked = [];
  globalThis.fetch = async (url) => {
    asked.push(url);
    const q = new URL(url, 'http://localhost').searchParams;
    const w = q.get('weights')?.split(',').map(Number) ?? null;
    return new Response(JSON.stringify(report(q.get('method'), serverIds, w)), { status: 200 });
  };
  return asked;
}

const settle = () => new Promise((r) => setTimeout(r, 250));

test('weights are sent with two decimals summing to one', () => {
  assert.equal(weightsParam(0.5), '0.50,0.50');
  assert.equal(weightsParam(0.7), '0.70,0.30');
  assert.equal(weightsParam(1), '1.00,0.00');
});

test('the picks ask once per front and weights, and answer only for that front and weights', async () => {
  const asked = stubServer([3, 1, 2]);
  let changes = 0;
  const picks = createPicks(7, () => { changes += 1; });
  picks.update([1, 2, 3], '0.70,0.30');
  picks.update([1, 2, 3], '0.70,0.30');
  await settle();
  assert.deepEqual(asked, [
    '/api/studies/7/pick?method=knee',
    '/api/studies/7/pick?method=compromise&weights=0.70,0.30',
    '/api/studies/7/pick?method=pseudo-weights&weights=0.70,0.30',
  ]);
  assert.equal(changes, 1);
  // The same front in another order is the same front; another front is not.
  const answer = picks.current([2, 3, 1]);
  assert.equal(answer.compromise.method, 'compromise');
  assert.deepEqual(answer.compromise.weights, [0.7, 0.3]);
  assert.equal(picks.current([1, 2]), null);
  // New weights: no answer until the server's arrives (a mark always stands for the slider's value).
  picks.update([1, 2, 3], '0.20,0.80');
  assert.equal(picks.current([1, 2, 3]), null);
  await settle();
  assert.deepEqual(picks.current([1, 2, 3]).pseudo.weights, [0.2, 0.8]);
  assert.equal(asked.length, 6);
  assert.deepEqual([...rowsById(answer.knee).keys()], [3, 1, 2]);
  assert.equal(rowsById(answer.knee).get(1).knee, true);
});

test('a failed request is reported, not shown as picks', async () => {
  globalThis.fetch = async () => new Response(JSON.stringify({ error: 'no study with id 9', field: null }), { status: 404 });
  const picks = createPicks(9, () => {});
  picks.update([1], '0.50,0.50');
  await settle();
  assert.equal(picks.current([1]), null);
  assert.equal(picks.error(), 'no study with id 9');
});
