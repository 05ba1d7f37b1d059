// Unit tests of the study page's pure helpers (web/src/pareto.js): node --test tests/browser/pareto.test.mjs
import assert from 'node:assert/strict';
import { test } from 'node:test';

import { clusterColor, designFronts, nonDominated, upToGeneration } from '../../web/src/pareto.js';

let nextId = 1;
function ev(design, mse, e, { feasible = true, generation = 0, cluster = design } = {}) {
  return {
    evaluation_id: nextId++, design_id: design, cluster, generation, feasible,
    mse_total_m2: feasible ? mse : null, energy_j: feasible ? e : null,
  };
}

test('the front keeps the non-dominated feasible points by increasing MSE', () => {
  const pts = [ev(1, 1, 5), ev(1, 2, 3), ev(2, 3, 4), ev(2, 4, 1), ev(3, 0.5, 9), ev(3, 0.1, 1, { feasible: false })];
  const front = nonDominated(pts).map((p) => [p.mse_total_m2, p.energy_j]);
  assert.deepEqual(front, [[0.5, 9], [1, 5], [2, 3], [4, 1]]);
});

test('equal points both stay on the front; a point equal in one objective and worse in the other does not', () => {
  const front = nonDominated([ev(1, 1, 2), ev(2, 1, 2), ev(3, 1, 3), ev(4, 2, 2)]);
  assert.deepEqual(front.map((p) => p.design_id), [1, 2]);
});

test('no feasible point gives an empty front', () => {
  assert.deepEqual(nonDominated([ev(1, 0, 0, { feasible: false })]), []);
  assert.deepEqual(nonDominated([]), []);
});

test('design fronts join each front design\'s own non-dominated points (paper Fig. 4b)', () => {
  const pts = [ev(7, 1, 10), ev(7, 2, 6), ev(7, 3, 7), ev(9, 4, 2), ev(9, 5, 1), ev(4, 9, 9)];
  const front = nonDominated(pts);
  const fronts = designFronts(pts, front);
  assert.deepEqual(fronts.map((f) => f.design_id), [7, 9]);
  assert.deepEqual(fronts[0].points.map((p) => p.mse_total_m2), [1, 2]);
  assert.deepEqual(fronts[1].points.map((p) => p.mse_total_m2), [4, 5]);
});

test('generation filter keeps generations up to g', () => {
  const pts = [ev(1, 1, 1, { generation: 0 }), ev(1, 1, 1, { generation: 1 }), ev(1, 1, 1, { generation: 2 })];
  assert.equal(upToGeneration(pts, 1).length, 2);
});

test('cluster colours run from violet to red and differ between clusters', () => {
  assert.equal(clusterColor(0, 3), clusterColor(0, 3));
  assert.notEqual(clusterColor(0, 3), clusterColor(2, 3));
  assert.match(clusterColor(2, 3), /^rgb\(2\d\d, \d+, \d+\)$/);
  assert.equal(clusterColor(0, 1), clusterColor(0, 1));
});
