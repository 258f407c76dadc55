// The planner page's entry: it loads the core (pkg/core/, built from web/src/lib.rs, which
// does everything that is about instances and plans: generating, checking, reading and
// writing files), the presets and the model index, wires the page and brings back the
// user's work: from a link, from the last visit, or a generated instance. The modules:
// state.js (the work, undo, the screen state, the status line), setup.js (the generator's
// form and the links), solving.js (planning through the worker, worker.js), files.js
// (opening and saving), drawing.js (the map as an editor), render.js (drawing the page from
// the state) and wire.js (what each control does).
import init, * as core from '../pkg/core/c2t_web.js';
import { MapView } from './map.js';
import { renderAll } from './render.js';
import { DEFAULT_SETUP, fillForm, generateFrom, openLink } from './setup.js';
import { renderSolverOptions } from './solving.js';
import { $, afterChange, catalogue, errorText, onRender, say, setMapView, setWork, work } from './state.js';
import { restoreWork } from './storage.js';
import { wire } from './wire.js';

async function main() {
  setMapView(new MapView($('map')));
  say('Loading the planner…');
  try {
    await init();
  } catch (error) {
    say(`The planner could not load (${errorText(error)}). Build it with the README's main command, which writes pkg/.`, 'error');
    return;
  }
  catalogue.presets = core.presets();
  $('preset').insertAdjacentHTML('beforeend', catalogue.presets.map((p) => `<option value="${p.name}">${p.name}</option>`).join(''));
  try {
    const response = await fetch('models/index.json');
    if (!response.ok) throw new Error(`models/index.json: ${response.status} ${response.statusText}`);
    catalogue.models = (await response.json()).models;
  } catch (error) {
    say(`No trained models found (${errorText(error)}); the classical solvers still work.`, 'warning');
  }
  $('solver').innerHTML = catalogue.models.map((m) => `<option value="model:${m.id}">${m.label} (model)</option>`).join('')
    + '<option value="greedy">Greedy (nearest open task)</option><option value="search">Search (LNS, time limit)</option>';
  onRender(renderAll);
  wire();
  renderSolverOptions();

  const stored = restoreWork(core.checkInstance, say, errorText);
  const linked = await openLink(stored);
  // A link pasted into this tab changes only the hash: open it the same way.
  window.addEventListener('hashchange', async () => {
    if (await openLink(work.instance ? work : null)) afterChange({ keepTime: true });
  });
  if (!work.instance && stored) {
    setWork(stored);
    if ($('status').className !== 'warning') say('Your work from the last visit is back.');
  }
  if (!work.instance) {
    fillForm(DEFAULT_SETUP);
    setWork({ instance: generateFrom(DEFAULT_SETUP), plans: [], shown: -1, compare: -1 });
    say('Ready: generate or draw an instance, then plan it.');
  }
  afterChange({ keepTime: linked });
  // Offline once served: the service worker keeps the last copy of every file.
  navigator.serviceWorker?.register('sw.js').catch((error) => console.warn(`no offline copy: ${errorText(error)}`));
  document.body.dataset.ready = 'true';
}

main();
