// The encoder panel's note on the decoder's priors, from `web/attention.js` alone (no
// browser): it names each prior the model has, with the weights the inspection carries.
// No shipped model has the density prior, so the browser suite never reaches its sentence.
import test from 'node:test';
import assert from 'node:assert/strict';
import { renderLayers } from '../../web/attention.js';

// An MHA-only inspection, so that the panel holds the priors' note and one sentence more.
const inspection = (priors) => ({ channels: [], layers: [], ...priors });

test('the priors note names the distance prior and, where the model has it, the density prior', () => {
  const container = {};
  renderLayers(container, inspection({ distance_prior: [28.451, 10.37] }));
  assert.match(container.innerHTML, /id="distance-prior">Distance prior \(beyond the paper\): every \(UAV, task\) pair's logit gets −\(28\.45 × the leg's length \+ 10\.37 × /);
  assert.doesNotMatch(container.innerHTML, /Density prior/);

  renderLayers(container, inspection({ distance_prior: [28.451, 10.37], density_prior: [2.214, 0.1] }));
  assert.match(container.innerHTML, /Density prior: each task's logit also gets 2\.21 × ln\(1 \+ the open tasks around it, each weighed exp\(−distance \/ 0\.10\)\), before the best task's bias is taken away\./);

  renderLayers(container, inspection({}));
  assert.doesNotMatch(container.innerHTML, /prior/i);
  assert.match(container.innerHTML, /no Causal-Graph Attention branch/);
});
