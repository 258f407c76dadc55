// The heatmap's sentences for the base, from `web/explain.js` alone (no browser): why a
// UAV's base cell is masked depends on the earlier picks, on whether the UAV is home, and on
// the model's return rule.
import test from 'node:test';
import assert from 'node:assert/strict';
import { pairText } from '../../web/explain.js';

// Two UAVs, the base and two tasks; UAV 0 has task 2 open, UAV 1 nothing (it is home).
const pick = { uav: 0, node: 2, probabilities: [[0, 0.25, 0.75], [0, 0, 0]] };

test('a base cell is explained by the earlier pick, the return rule or the UAV being home', () => {
  assert.equal(pairText(0, 0, pick, [pick], null, true), 'UAV 0 → the base: masked, a task is still open to UAV 0, and this model sends a UAV home only when none is.');
  assert.equal(pairText(0, 0, pick, [pick], null, false), 'UAV 0 → the base: masked, UAV 0 is back at the base.');
  assert.equal(pairText(1, 0, pick, [pick], null, true), 'UAV 1 → the base: masked, UAV 1 is back at the base.');
  const second = { uav: 1, node: 0, probabilities: [[0, 0, 0], [1, 0, 0]] };
  assert.equal(pairText(0, 0, second, [pick, second], null, true), 'UAV 0 → the base: masked, UAV 0 already has task 2 this round.');
  assert.equal(pairText(0, 2, pick, [pick], null, true), 'UAV 0 → task 2: p = 0.750 before this pick.');
});
