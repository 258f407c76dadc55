// Drawing the page from the state: the map (with the selection, the comparison, the
// step-through story and the attention shown on it), the playback controls and the range
// bars, the sentences that say why, the round, task and layer views of the model's
// attention, the instance panel and the results table. Views below the map are rebuilt only
// when what they show changes, since the animation redraws every frame.
import * as core from '../pkg/core/c2t_web.js';
import { renderLayers, renderNode, renderRound } from './attention.js';
import * as edit from './editor.js';
import { narration, pairText, roundStory, whyText } from './explain.js';
import { colour, remainingAt } from './timeline.js';
import { $, INSPECTION_TASK_LIMIT, afterChange, editInstance, editing, errorText, history, lineOf, mapView, rounds, screen, setWork, shownPlan, work } from './state.js';

// ---------------------------------------------------------------- playback

export function setTime(t) {
  screen.t = Math.max(0, Math.min(rounds(), t));
  renderPlayback();
}

export function play() {
  if (rounds() === 0) return;
  if (screen.playing) {
    screen.playing = false;
    renderPlayback();
    return;
  }
  if (screen.t >= rounds()) screen.t = 0;
  screen.playing = true;
  // Stepping through, play runs one round and stops at the next.
  const stop = screen.stepThrough ? Math.min(rounds(), Math.floor(screen.t + 1e-9) + 1) : rounds();
  let last = performance.now();
  // The clock is read here rather than taken from requestAnimationFrame's timestamp, which
  // may precede the moment play was pressed.
  const frame = () => {
    if (!screen.playing) return;
    const now = performance.now();
    const speed = Number($('speed').value);
    screen.t = Math.min(stop, screen.t + ((now - last) / 1000) * speed);
    last = now;
    if (screen.t >= stop) screen.playing = false;
    renderPlayback();
    if (screen.playing) requestAnimationFrame(frame);
  };
  requestAnimationFrame(frame);
  renderPlayback();
}

// ---------------------------------------------------------------- the map

// What the map shows now: the instance, the plan on screen and the one compared, the
// round, the selection and its highlights.
export function mapState() {
  const instance = screen.preview ?? work.instance;
  const entry = shownPlan();
  const compare = work.plans[work.compare] && work.compare !== work.shown ? work.plans[work.compare] : null;
  return {
    instance,
    line: screen.preview ? null : lineOf(entry),
    compare: screen.preview ? null : lineOf(compare),
    t: screen.t,
    selected: screen.selected,
    labels: screen.labels,
    highlights: renderNodeView(entry?.result.inspection),
    history: screen.preview ? null : historyAttention(entry),
    story: screen.stepThrough && entry && !screen.preview ? storyAt(entry) : null,
    messages: screen.preview ? null : channelMessages(entry),
  };
}

// Each node's weighted message in the channel chosen for the map, in the layer shown
// (weight × message norm, as the task view lists them), or null.
function channelMessages(entry) {
  const inspection = entry?.result.inspection;
  if (!inspection || screen.cgaChannel < 0 || editing()) return null;
  const layer = inspection.layers[layerIndex(inspection)];
  const norms = layer?.message_norms?.[screen.cgaChannel];
  if (!norms) return null;
  const weight = layer.channel_weights[screen.cgaChannel];
  return norms.map((n) => n * weight);
}

// The round about to be played, for the step-through drawing.
function storyAt(entry) {
  try {
    return roundStory(entry, Math.floor(screen.t + 1e-9) + 1, statusesAt);
  } catch {
    return null;
  }
}

// The PHA weights of the round about to be played, when the round view shows them and its
// box asks for them on the map.
function historyAttention(entry) {
  const inspection = entry?.result.inspection;
  if (!inspection || !screen.phaOnMap || editing()) return null;
  // The round the round view shows (see renderRoundView), and only when it shows one.
  if (entry.result.source && entry.result.source.kind !== 'greedy') return null;
  const round = Math.max(1, Math.min(inspection.rounds.length, Math.floor(screen.t + 1e-9) || 1));
  const weights = inspection.rounds[round - 1]?.history_attention;
  return weights?.length ? weights : null;
}

export function drawMap() {
  mapView.draw({
    ...mapState(),
    link: screen.drag?.kind === 'link' ? { from: screen.drag.from, to: screen.drag.to } : null,
  });
}

// ---------------------------------------------------------------- the views

// What the views below the map last showed, so that the animation, which redraws the map
// every frame, rebuilds them only when what they show changes.
const shownViews = { node: null, highlights: null, round: null };

// The selected task's encoder view; returns its highlights for the map.
function renderNodeView(inspection) {
  const active = inspection && screen.selected != null && !editing();
  const layer = inspection ? layerIndex(inspection) : -1;
  const key = [inspection, layer, active ? screen.selected : null];
  if (shownViews.node && key.every((k, i) => k === shownViews.node[i])) return shownViews.highlights;
  shownViews.node = key;
  if (active) shownViews.highlights = renderNode($('node-view'), inspection, layer, screen.selected);
  else {
    shownViews.highlights = null;
    $('node-view').innerHTML = inspection ? '<p class="note">Click a task to see what the encoder does there.</p>' : '';
  }
  return shownViews.highlights;
}

function layerIndex(inspection) {
  const layers = inspection.layers.length;
  return screen.layer < 0 || screen.layer >= layers ? layers - 1 : screen.layer;
}

export function renderPlayback() {
  const total = rounds();
  const round = Math.floor(screen.t + 1e-9);
  $('scrubber').max = String(total);
  $('scrubber').value = String(round);
  $('round-label').textContent = `Round ${round} of ${total}`;
  renderNarration();
  $('play').textContent = screen.playing ? 'Pause' : 'Play';
  const line = lineOf(shownPlan());
  const bars = $('range-bars');
  if (line && work.instance) {
    bars.innerHTML = work.instance.uavs
      .map((uav, u) => {
        const left = remainingAt(line, u, screen.t);
        const share = Math.max(0, Math.min(1, left / uav.range));
        return `<div class="range-bar"><span class="name" style="color:${colour(u)}">UAV ${u}</span><span class="track"><span style="width:${(100 * share).toFixed(1)}%;background:${colour(u)}"></span></span><span class="value">${left.toFixed(3)} / ${uav.range}</span></div>`;
      })
      .join('');
  } else bars.innerHTML = '';
  renderRoundView();
  renderWhy();
  drawMap();
}

// Makes the views below the map rebuild at the next render (their inspection came).
export function forgetViews() {
  shownViews.node = null;
  shownViews.round = null;
  narrated = { entry: null, round: -1 };
}

// ---------------------------------------------------------------- why (a task at a round)

// The core's statuses of every task before the round after the one shown, for the shown
// plan; computed once per plan and round.
let whyCache = { entry: null, round: -1, statuses: null };

function statusesAt(entry, round) {
  if (whyCache.entry !== entry || whyCache.round !== round) {
    whyCache = { entry, round, statuses: core.explainRound(work.instance, entry.result.plan, round) };
  }
  return whyCache.statuses;
}

let narrated = { entry: null, round: -1 };

function renderNarration() {
  const line = $('narration');
  const entry = shownPlan();
  const round = Math.floor(screen.t + 1e-9) + 1;
  if (narrated.entry === entry && narrated.round === round) return;
  narrated = { entry, round };
  if (!entry || !work.instance) {
    line.textContent = '';
    return;
  }
  try {
    line.textContent = narration(entry, round, statusesAt);
  } catch (error) {
    line.textContent = `No narration: ${errorText(error)}`;
  }
}

export function renderWhy() {
  const line = $('why');
  const entry = shownPlan();
  const task = screen.hover || screen.selected;
  if (!entry || !work.instance || editing()) {
    line.textContent = '';
    return;
  }
  if (!task) {
    line.textContent = 'Point at a task (or tap it) to see why it is or is not taken.';
    return;
  }
  const round = Math.floor(screen.t + 1e-9) + 1;
  try {
    line.textContent = whyText(task, statusesAt(entry, round)[task - 1], round);
  } catch (error) {
    line.textContent = `No explanation: ${errorText(error)}`;
  }
}

function renderRoundView() {
  const entry = shownPlan();
  const inspection = entry?.result.inspection;
  const container = $('round-view');
  if (!inspection) return;
  const round = Math.max(1, Math.min(inspection.rounds.length, Math.floor(screen.t + 1e-9) || 1));
  const key = [entry.result, round, screen.pick];
  if (shownViews.round && key.every((k, i) => k === shownViews.round[i])) return;
  shownViews.round = key;
  if (entry.result.source && entry.result.source.kind !== 'greedy') {
    const source = entry.result.source;
    const of = source.k ? ` of symmetry ${source.k}` : '';
    const from = { symmetry: `symmetry ${source.k} of the square`, sample: `sample ${source.index + 1}${of}`, beam: `the beam search${of}`, search: `the search, started from the model's plan (ATCR ${source.modelReport?.metrics.atcr.toFixed(2)}%)` }[source.kind];
    container.innerHTML = `<p class="note">The kept plan came from ${from}; the attention shown is that of the plain greedy decoding, whose rounds differ from this plan's, so no per-round decision is shown.</p>`;
    return;
  }
  renderRound(container, inspection, round, screen.pick);
  container.querySelectorAll('button[data-pick]').forEach((b) => b.addEventListener('click', () => {
    screen.pick = Number(b.dataset.pick);
    renderRoundView();
  }));
  // Pointing at a cell of the decision heatmap says what it holds: the pair's probability,
  // or why the pair is masked.
  const canvas = container.querySelector('canvas.heatmap');
  const view = inspection.rounds[round - 1];
  if (canvas && view?.picks.length) {
    const why = document.createElement('p');
    why.className = 'caption';
    why.id = 'heatmap-why';
    why.textContent = 'Point at a cell to see its probability, or why the pair is masked.';
    canvas.after(why);
    canvas.addEventListener('pointermove', (event) => {
      const pick = view.picks[Math.min(screen.pick, view.picks.length - 1)];
      const rect = canvas.getBoundingClientRect();
      const columns = pick.probabilities[0].length;
      const j = Math.floor(((event.clientX - rect.left) / rect.width) * columns);
      const u = Math.floor(((event.clientY - rect.top) / rect.height) * pick.probabilities.length);
      if (u < 0 || j < 0 || u >= pick.probabilities.length || j >= columns) return;
      let statuses = null;
      try {
        statuses = statusesAt(entry, round);
      } catch {
        statuses = null;
      }
      why.textContent = pairText(u, j, pick, view.picks, statuses, inspection.return_when_stuck);
    });
  }
  const onMap = container.querySelector('#pha-on-map');
  if (onMap) {
    onMap.checked = screen.phaOnMap;
    onMap.addEventListener('change', () => {
      screen.phaOnMap = onMap.checked;
      drawMap();
    });
  }
}

function renderInstancePanel() {
  const instance = work.instance;
  if (!instance) return;
  const deps = instance.dependencies.length;
  $('instance-summary').textContent = `${instance.name || 'unnamed'}: ${instance.tasks.length} tasks, ${deps} dependencies, ${instance.uavs.length} UAVs.`;
  $('uav-count').value = instance.uavs.length;
  const ranges = $('uav-ranges');
  ranges.innerHTML = instance.uavs.map((u, i) => `<label style="color:${colour(i)}">UAV ${i} range <input type="number" min="0.01" step="any" data-uav="${i}" value="${u.range}"></label>`).join('');
  ranges.querySelectorAll('input').forEach((input) => input.addEventListener('change', () => {
    const range = Number(input.value);
    editInstance(edit.setRange(work.instance, Number(input.dataset.uav), range), `UAV ${input.dataset.uav} now has range ${range}.`);
  }));
  const selected = screen.selected;
  $('reward-label').hidden = !(editing() && selected);
  if (editing() && selected) $('reward').value = instance.tasks[selected - 1].reward;
  $('undo').disabled = history.past.length === 0;
  $('redo').disabled = history.future.length === 0;
  $('delete-task').disabled = !(editing() && selected);
  $('map').classList.toggle('editing', editing());
}

function renderResults() {
  const body = $('results').querySelector('tbody');
  body.innerHTML = work.plans
    .map((p, i) => {
      const m = p.result.report.metrics;
      const time = Number.isFinite(p.result.planningMs) ? `${p.result.planningMs.toFixed(0)} ms` : '—';
      return `<tr data-plan="${i}"><td><input type="radio" name="show" value="${i}" ${i === work.shown ? 'checked' : ''} aria-label="Show ${p.label}"></td>`
        + `<td><input type="radio" name="compare" value="${i}" ${i === work.compare ? 'checked' : ''} aria-label="Compare with ${p.label}"></td>`
        + `<td>${p.label}${p.result.backend ? ` <small>(${p.result.backend})</small>` : ''}</td><td class="atcr">${m.atcr.toFixed(2)}%</td><td>${m.tasks_done} of ${m.tasks}</td><td>${m.rounds}</td><td>${time}</td></tr>`;
    })
    .join('');
  if (work.plans.length > 1) body.insertAdjacentHTML('beforeend', '<tr><td></td><td><input type="radio" name="compare" value="-1" aria-label="Compare with nothing"></td><td colspan="5">no comparison</td></tr>');
  body.querySelectorAll('input[name=show]').forEach((r) => r.addEventListener('change', () => {
    setWork({ ...work, shown: Number(r.value) });
    afterChange();
  }));
  body.querySelectorAll('input[name=compare]').forEach((r) => r.addEventListener('change', () => {
    setWork({ ...work, compare: Number(r.value) });
    afterChange({ keepTime: true });
  }));
  const entry = shownPlan();
  const distances = $('distances');
  if (!entry) {
    distances.innerHTML = '';
    return;
  }
  const m = entry.result.report.metrics;
  const other = work.plans[work.compare] && work.compare !== work.shown ? work.plans[work.compare] : null;
  const versus = other ? ` Compared with ${other.label}: ${(m.atcr - other.result.report.metrics.atcr >= 0 ? '+' : '')}${(m.atcr - other.result.report.metrics.atcr).toFixed(2)} points ATCR, ${m.tasks_done - other.result.report.metrics.tasks_done >= 0 ? '+' : ''}${m.tasks_done - other.result.report.metrics.tasks_done} tasks.` : '';
  distances.innerHTML = `<p id="result-summary"><strong>${entry.label}</strong>: ATCR ${m.atcr.toFixed(2)}%, ${m.tasks_done} of ${m.tasks} tasks, ${m.rounds} rounds.${versus}</p>`
    + `<ul>${m.distance.map((d, u) => `<li style="color:${colour(u)}">UAV ${u}: distance ${d.toFixed(3)} of ${work.instance.uavs[u].range}</li>`).join('')}</ul>`;
}

function renderAttention() {
  const inspection = shownPlan()?.result.inspection;
  $('attention').hidden = Boolean(inspection);
  $('attention-detail').hidden = !inspection;
  if (!inspection) {
    const tasks = work.instance?.tasks.length ?? 0;
    const entry = shownPlan();
    $('attention').innerHTML = entry?.solver !== 'model'
      ? '<p class="note">Plan with a model to see its attention.</p>'
      : entry.inspecting
        ? '<p class="note" id="inspecting">Computing the attention views of this plan…</p>'
      : entry.inspectionError
        ? `<p class="note">The attention views could not be computed: ${entry.inspectionError}</p>`
      : tasks > INSPECTION_TASK_LIMIT
        ? `<p class="note">The attention views are computed for instances of up to ${INSPECTION_TASK_LIMIT} tasks: they grow with the square of the tasks, and this instance has ${tasks}. The plan itself has no such limit.</p>`
        : '<p class="note">The attention of this plan was not kept (it is not stored across reloads when the browser\'s storage is short); plan again to see it.</p>';
    return;
  }
  const select = $('layer');
  select.innerHTML = inspection.layers.map((_, l) => `<option value="${l}">${l + 1}</option>`).join('');
  select.value = String(layerIndex(inspection));
  const channel = $('cga-on-map');
  channel.innerHTML = '<option value="-1">none</option>' + inspection.channels.map((name, c) => `<option value="${c}">${name}</option>`).join('');
  if (screen.cgaChannel >= inspection.channels.length) screen.cgaChannel = -1;
  channel.value = String(screen.cgaChannel);
  renderLayers($('layers'), inspection);
}

export function renderAll() {
  renderInstancePanel();
  renderResults();
  renderAttention();
  renderPlayback();
}
