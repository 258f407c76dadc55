// Files the page opens and saves: instances and plans (checked by the core, the work left
// as it was when one is refused), pictures of the map and the animation.
import * as core from '../pkg/core/c2t_web.js';
import { animationWebm, picturePng, pictureSvg } from './picture.js';
import { mapState } from './render.js';
import { $, afterChange, commit, errorText, mapView, say, screen, setWork, shownPlan, work } from './state.js';

// Hands `data` (text or a Blob) to the browser as a file to save.
export function download(name, data, type = 'application/json') {
  const url = URL.createObjectURL(data instanceof Blob ? data : new Blob([data], { type }));
  const a = document.createElement('a');
  a.href = url;
  a.download = name;
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 1000);
}

export async function openInstance(file) {
  try {
    const instance = core.parseInstance(await file.text());
    commit({ instance, plans: [], shown: -1, compare: -1 });
    say(`Opened ${file.name}.`);
  } catch (error) {
    say(`${file.name}: ${errorText(error)} — the current work is unchanged.`, 'error');
  }
}

export async function openPlan(file) {
  if (!work.instance) return;
  try {
    const result = core.importPlan(work.instance, await file.text());
    result.planningMs = NaN;
    setWork({ ...work, plans: [...work.plans, { label: `File ${file.name}`, solver: 'file', result }], shown: work.plans.length });
    afterChange();
    say(`Opened ${file.name}.`);
  } catch (error) {
    say(`${file.name}: ${errorText(error)} — the current work is unchanged.`, 'error');
  }
}

// Records the plan on screen from start to end as a WebM video and saves it.
export async function saveAnimation() {
  const entry = shownPlan();
  if (!entry) return say('There is no plan to animate yet.');
  const button = $('save-webm');
  button.disabled = true;
  try {
    const view = { ...mapState(), compare: null };
    const video = await animationWebm(view, entry.label, mapView.size, (round, rounds) => {
      say(`Recording the animation: round ${round} of ${rounds}.`);
    });
    download(`${work.instance.name || 'instance'}-plan.webm`, video, 'video/webm');
    say('The animation is saved.');
  } catch (error) {
    say(`The animation could not be recorded: ${errorText(error)}`, 'error');
  } finally {
    button.disabled = false;
  }
}

// Saves the map at the round on screen, with its caption, as PNG or SVG.
export async function savePicture(kind) {
  const view = mapState();
  const label = shownPlan()?.label ?? 'No plan';
  const name = `${work.instance.name || 'instance'}-round-${Math.floor(screen.t)}.${kind}`;
  try {
    if (kind === 'svg') download(name, pictureSvg(view, label, mapView.size), 'image/svg+xml');
    else download(name, await picturePng(view, label, mapView.size), 'image/png');
  } catch (error) {
    say(`The picture could not be made: ${errorText(error)}`, 'error');
  }
}

// Saves the instance as JSON.
export function saveInstance() {
  try {
    download(`${work.instance.name || 'instance'}.json`, core.instanceJson(work.instance));
  } catch (error) {
    say(errorText(error), 'error');
  }
}

// Saves the plan on screen as JSON.
export function savePlan() {
  const entry = shownPlan();
  if (!entry) return say('There is no plan to save yet.');
  download(`${work.instance.name || 'instance'}-plan.json`, core.planJson(entry.result.plan));
}
