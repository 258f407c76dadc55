// The attention views of a model's plan, drawn from the inspection the network returns
// with it (`c2t::model::decode::Inspection`): nothing here is recomputed, only shown.
import { colour } from './timeline.js';

const escape = (text) => String(text).replace(/[&<>"]/g, (c) => ({ '&': '&amp;', '<': '&lt;', '>': '&gt;', '"': '&quot;' })[c]);

// A horizontal bar chart as SVG: one labelled bar per value in [0, max].
function bars(labels, values, { max = Math.max(1e-9, ...values), width = 220, fill = '#4a78b5' } = {}) {
  const row = 16;
  const labelWidth = 64;
  const scale = (width - labelWidth - 44) / max;
  const items = values.map((v, i) => {
    const y = i * row;
    const w = Math.max(0, v * scale);
    return `<text x="0" y="${y + 12}" font-size="11">${escape(labels[i])}</text>`
      + `<rect x="${labelWidth}" y="${y + 3}" width="${w.toFixed(1)}" height="${row - 5}" fill="${fill}"></rect>`
      + `<text x="${(labelWidth + w + 4).toFixed(1)}" y="${y + 12}" font-size="11">${v.toFixed(3)}</text>`;
  });
  return `<svg class="bars" width="${width}" height="${values.length * row}" role="img">${items.join('')}</svg>`;
}

// Each channel's share of a layer's fused CGA message: its weight times the mean norm of
// its message over the tasks, as fractions of their sum. A channel's weight alone says
// little, since its own projection can scale its message as well (docs/TRAINING.md).
function channelShares(layer) {
  const contributions = layer.message_norms.map((norms, c) => {
    const tasks = norms.slice(1);
    const mean = tasks.length > 0 ? tasks.reduce((a, b) => a + b, 0) / tasks.length : 0;
    return layer.channel_weights[c] * mean;
  });
  const total = contributions.reduce((a, b) => a + b, 0);
  return contributions.map((v) => (total > 0 ? v / total : 0));
}

// Per encoder layer: the MHA/CGA mix softmax(beta), the CGA channel weights softmax(alpha),
// and each channel's share of the fused message.
export function renderLayers(container, inspection) {
  const prior = inspection.distance_prior
    ? `<p class="note" id="distance-prior">Distance prior (beyond the paper): every (UAV, task) pair's logit gets −(${inspection.distance_prior[0].toFixed(2)} × the leg's length + ${inspection.distance_prior[1].toFixed(2)} × the share of the UAV's remaining range that the leg and the way home take), on top of what the attention computes.${
        inspection.density_prior
          ? ` Density prior: each task's logit also gets ${inspection.density_prior[0].toFixed(2)} × ln(1 + the open tasks around it, each weighed exp(−distance / ${inspection.density_prior[1].toFixed(2)})), before the best task's bias is taken away.`
          : ''
      }</p>`
    : '';
  if (inspection.channels.length === 0) {
    container.innerHTML = `${prior}<p class="note">This model has no Causal-Graph Attention branch (MHA only), so there are no channel weights or mix to show.</p>`;
    return;
  }
  container.innerHTML = prior + inspection.layers
    .map((layer, l) => `<figure class="layer" data-layer="${l}"><figcaption>Layer ${l + 1}</figcaption>`
      + `<div class="mix" title="softmax(beta): MHA ${layer.mix[0].toFixed(3)}, CGA ${layer.mix[1].toFixed(3)}">`
      + `<span style="width:${(100 * layer.mix[0]).toFixed(1)}%">MHA ${(100 * layer.mix[0]).toFixed(0)}%</span>`
      + `<span style="width:${(100 * layer.mix[1]).toFixed(1)}%">CGA ${(100 * layer.mix[1]).toFixed(0)}%</span></div>`
      + '<p class="caption">Channel weights softmax(alpha):</p>'
      + bars(inspection.channels, layer.channel_weights, { max: 1 })
      + '<p class="caption">Share of the fused message (weight × mean message norm over the tasks):</p>'
      + bars(inspection.channels, channelShares(layer), { max: 1, fill: '#6a9c52' })
      + '</figure>')
    .join('');
}

// What the encoder did at one node in one layer: its per-channel CGA message norms and
// the nodes its MHA heads attend to most. Returns the map's highlights (the top nodes
// over all heads, weights in [0, 1]).
export function renderNode(container, inspection, layerIndex, node, top = 3) {
  const layer = inspection.layers[layerIndex];
  const name = node === 0 ? 'the base' : `task ${node}`;
  let html = `<h4>${name}, layer ${layerIndex + 1}</h4>`;
  if (layer.message_norms.length > 0) {
    html += '<p class="caption">CGA message per channel, as it enters the fused message (channel weight × norm of the message this node receives):</p>';
    html += bars(inspection.channels, layer.message_norms.map((channel, c) => layer.channel_weights[c] * channel[node]), { fill: '#6a9c52' });
  }
  const strongest = new Map();
  const heads = layer.attention.map((head, h) => {
    const row = head[node];
    const order = row.map((w, j) => [w, j]).filter(([, j]) => j !== node).sort((a, b) => b[0] - a[0]).slice(0, top);
    for (const [w, j] of order) strongest.set(j, Math.max(strongest.get(j) ?? 0, w));
    return `<li>head ${h + 1}: ${order.map(([w, j]) => `${j === 0 ? 'base' : j} (${w.toFixed(2)})`).join(', ')}</li>`;
  });
  html += `<p class="caption">MHA: the ${top} nodes each head attends to most (weight):</p><ul class="heads">${heads.join('')}</ul>`;
  container.innerHTML = html;
  const max = Math.max(1e-9, ...strongest.values());
  return [...strongest].map(([j, w]) => ({ node: j, weight: w / max }));
}

// One round of the decoder: the probabilities over (UAV, node) pairs before a pick as a
// heatmap (rows: UAVs, columns: nodes, the chosen pair boxed), and each UAV's PHA
// attention over its own history.
export function renderRound(container, inspection, round, pickIndex) {
  const view = inspection.rounds[round - 1];
  if (!view) {
    container.innerHTML = `<p class="note">Round ${round} has no decision to show.</p>`;
    return;
  }
  const picks = view.picks;
  const pick = picks[Math.min(pickIndex, picks.length - 1)];
  const buttons = picks
    .map((p, i) => `<button type="button" data-pick="${i}" class="${p === pick ? 'active' : ''}" title="UAV ${p.uav} → ${p.node === 0 ? 'base' : `task ${p.node}`}">pick ${i + 1}</button>`)
    .join('');
  container.innerHTML = `<h4>Decision of round ${round}</h4>`
    + (picks.length === 0 ? '<p class="note">Every UAV was already home.</p>' : `<div class="picks">${buttons}</div>`
      + `<p class="caption">Probabilities before pick ${picks.indexOf(pick) + 1} (UAV ${pick.uav} → ${pick.node === 0 ? 'base' : `task ${pick.node}`}, p = ${pick.probabilities[pick.uav][pick.node].toFixed(3)}); rows are UAVs, columns nodes (0 is the base); masked pairs are blank; the boxes are the round's joint action, the thick one this pick.</p>`
      + '<canvas class="heatmap"></canvas>')
    + (view.history_attention.length > 0
      ? '<p class="caption">PHA: each UAV\'s attention over the nodes it has visited (rows are UAVs, columns nodes; darker is more). With the box below ticked, the map rings those nodes in the UAV\'s colour, stronger where the UAV attends more.</p><canvas class="pha-heatmap"></canvas>'
        + '<label class="toggle"><input type="checkbox" id="pha-on-map" checked> History attention on the map</label>'
      : '');
  if (pick) heatmap(container.querySelector('canvas.heatmap'), pick, picks);
  const pha = container.querySelector('canvas.pha-heatmap');
  if (pha) historyHeatmap(pha, view.history_attention);
  return picks.length;
}

// Each UAV's PHA weights over the nodes, one row per UAV in its colour, each row scaled to
// its largest weight.
function historyHeatmap(canvas, weights) {
  const rows = weights.length;
  const columns = weights[0]?.length ?? 0;
  const cell = Math.max(2, Math.min(14, Math.floor(600 / Math.max(1, columns))));
  const height = 14;
  canvas.width = Math.max(1, columns * cell);
  canvas.height = rows * height;
  const c = canvas.getContext('2d');
  weights.forEach((row, u) => {
    const max = Math.max(1e-9, ...row);
    c.fillStyle = colour(u);
    row.forEach((w, j) => {
      if (w <= 1e-4) return;
      c.globalAlpha = 0.1 + 0.9 * (w / max);
      c.fillRect(j * cell, u * height, cell, height - 1);
    });
  });
  c.globalAlpha = 1;
  canvas.title = 'PHA weights: each UAV over the nodes it has visited; darker is more';
}

// The chosen joint action is marked: every pair of the round boxed thinly, the pick
// shown boxed thickly.
function heatmap(canvas, pick, picks) {
  const rows = pick.probabilities.length;
  const columns = pick.probabilities[0].length;
  const cell = Math.max(2, Math.min(14, Math.floor(600 / columns)));
  const height = 14;
  canvas.width = columns * cell;
  canvas.height = rows * height;
  const c = canvas.getContext('2d');
  const max = Math.max(1e-9, ...pick.probabilities.flat());
  for (let u = 0; u < rows; u++) {
    for (let j = 0; j < columns; j++) {
      const p = pick.probabilities[u][j];
      if (p <= 1e-7) continue;
      const v = Math.sqrt(p / max);
      c.fillStyle = `rgba(200, 60, 20, ${(0.08 + 0.92 * v).toFixed(3)})`;
      c.fillRect(j * cell, u * height, cell, height - 1);
    }
  }
  c.strokeStyle = '#000';
  for (const p of picks) {
    c.lineWidth = p === pick ? 2.5 : 1;
    c.strokeRect(p.node * cell + 1, p.uav * height + 1, cell - 2, height - 3);
  }
  canvas.title = 'Probability of each (UAV, node) pair; darker is likelier; boxes: the round\'s joint action, the thick one this pick';
}
