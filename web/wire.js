// What each control, pointer event and key of the page does: the listeners, wired once at
// start.
import * as edit from './editor.js';
import { LINK_LIMIT } from './links.js';
import { deleteSelected, onPointerDown, onPointerMove, onPointerUp } from './drawing.js';
import { openInstance, openPlan, saveAnimation, saveInstance, savePicture, savePlan } from './files.js';
import { drawMap, play, renderAll, renderPlayback, renderWhy, setTime } from './render.js';
import { fillForm, generateFrom, setupFromForm, workLink } from './setup.js';
import { cancelPlanning, changeBackend, plan, renderSolverOptions } from './solving.js';
import { $, catalogue, commit, editInstance, errorText, redo, rounds, say, screen, shownPlan, undo, work } from './state.js';

export function wire() {
  $('preset').addEventListener('change', () => {
    const preset = catalogue.presets.find((p) => p.name === $('preset').value);
    if (preset) fillForm({ ...preset, preset: preset.name, seed: Number($('seed').value) });
  });
  for (const id of ['structure', 'tasks', 'uavs', 'range']) $(id).addEventListener('input', () => ($('preset').value = ''));
  $('generate-form').addEventListener('submit', (event) => {
    event.preventDefault();
    try {
      const setup = setupFromForm();
      const instance = generateFrom(setup);
      commit({ instance, plans: [], shown: -1, compare: -1 });
      say(`Generated ${instance.name}.`);
    } catch (error) {
      say(`Could not generate: ${errorText(error)}`, 'error');
    }
  });
  $('share').addEventListener('click', async () => {
    if (!work.instance) return;
    let link;
    try {
      link = await workLink();
    } catch (error) {
      say(`Could not make a link: ${errorText(error)}`, 'error');
      return;
    }
    const field = $('share-url');
    if (link.length > LINK_LIMIT) {
      field.hidden = true;
      say(`This instance is too large for a link (${link.length.toLocaleString('en')} characters after compression; a link holds up to ${LINK_LIMIT.toLocaleString('en')}). Save it as a file instead.`, 'warning');
      return;
    }
    field.hidden = false;
    field.value = link;
    field.select();
    const what = shownPlan() ? `this instance and its plan at round ${Math.floor(screen.t + 1e-9)}` : 'this instance';
    navigator.clipboard?.writeText(link).then(() => say(`Link copied: it opens ${what}.`), () => say(`The link below opens ${what}: copy it from the field.`));
  });
  $('edit-mode').addEventListener('change', () => {
    screen.drag = null;
    renderAll();
  });
  $('new-drawing').addEventListener('click', () => {
    if (editInstance(edit.emptyInstance(), 'A new, empty instance: turn on edit mode and click the map to add tasks (undo brings the old one back).')) {
      $('edit-mode').checked = true;
      renderAll();
    }
  });
  $('undo').addEventListener('click', undo);
  $('redo').addEventListener('click', redo);
  $('delete-task').addEventListener('click', deleteSelected);
  $('reward').addEventListener('change', () => {
    if (screen.selected) editInstance(edit.setReward(work.instance, screen.selected, Number($('reward').value)), `Task ${screen.selected} now has reward ${$('reward').value}.`);
  });
  $('uav-count').addEventListener('change', () => {
    const count = Number($('uav-count').value);
    if (!Number.isInteger(count) || count < 1) return say('The number of UAVs must be a whole number of at least 1.', 'error');
    editInstance(edit.setUavCount(work.instance, count), `The team now has ${count} UAVs.`);
  });
  $('instance-file').addEventListener('change', async (event) => {
    const file = event.target.files[0];
    if (file) await openInstance(file);
    event.target.value = '';
  });
  $('plan-file').addEventListener('change', async (event) => {
    const file = event.target.files[0];
    if (file) await openPlan(file);
    event.target.value = '';
  });
  $('export-instance').addEventListener('click', saveInstance);
  $('step-through').addEventListener('change', (event) => {
    screen.stepThrough = event.target.checked;
    renderPlayback();
  });
  $('save-png').addEventListener('click', () => savePicture('png'));
  $('save-svg').addEventListener('click', () => savePicture('svg'));
  $('save-webm').addEventListener('click', saveAnimation);
  $('export-plan').addEventListener('click', savePlan);

  const canvas = $('map');
  canvas.addEventListener('pointerdown', onPointerDown);
  canvas.addEventListener('pointermove', onPointerMove);
  canvas.addEventListener('pointerleave', () => {
    screen.hover = null;
    renderWhy();
  });
  canvas.addEventListener('pointerup', onPointerUp);
  canvas.addEventListener('pointercancel', () => {
    screen.drag = null;
    screen.preview = null;
    drawMap();
  });

  $('solver').addEventListener('change', renderSolverOptions);
  $('decoding').addEventListener('change', renderSolverOptions);
  $('backend').addEventListener('change', changeBackend);
  $('plan').addEventListener('click', plan);
  $('cancel').addEventListener('click', cancelPlanning);

  $('start').addEventListener('click', () => setTime(0));
  $('end').addEventListener('click', () => setTime(rounds()));
  $('back').addEventListener('click', () => setTime(Math.ceil(screen.t - 1e-9) - 1));
  $('forward').addEventListener('click', () => setTime(Math.floor(screen.t + 1e-9) + 1));
  $('play').addEventListener('click', play);
  $('scrubber').addEventListener('input', () => {
    screen.playing = false;
    setTime(Number($('scrubber').value));
  });
  $('layer').addEventListener('change', () => {
    screen.layer = Number($('layer').value);
    drawMap();
  });
  $('cga-on-map').addEventListener('change', () => {
    screen.cgaChannel = Number($('cga-on-map').value);
    drawMap();
  });

  document.addEventListener('keydown', (event) => {
    const typing = ['INPUT', 'SELECT', 'TEXTAREA'].includes(event.target.tagName) && event.target.type !== 'range' && event.target.type !== 'checkbox' && event.target.type !== 'radio';
    if (typing) return;
    const key = event.key;
    const ctrl = event.ctrlKey || event.metaKey;
    if (ctrl && key.toLowerCase() === 'z') {
      event.preventDefault();
      return event.shiftKey ? redo() : undo();
    }
    if (ctrl && key.toLowerCase() === 'y') {
      event.preventDefault();
      return redo();
    }
    if (ctrl || event.altKey) return;
    if (key === ' ') {
      event.preventDefault();
      play();
    } else if (key === 'ArrowRight') {
      event.preventDefault();
      setTime(Math.floor(screen.t + 1e-9) + 1);
    } else if (key === 'ArrowLeft') {
      event.preventDefault();
      setTime(Math.ceil(screen.t - 1e-9) - 1);
    } else if (key === 'Home' || key === 'End') {
      // The player's keys, not the page's: without this the page scrolls to its top or end.
      event.preventDefault();
      setTime(key === 'Home' ? 0 : rounds());
    } else if (key === 'e' || key === 'E') {
      $('edit-mode').checked = !$('edit-mode').checked;
      screen.drag = null;
      renderAll();
    } else if (key === 'l' || key === 'L') {
      screen.labels = !screen.labels;
      drawMap();
    } else if (key === 'Delete' || key === 'Backspace') {
      event.preventDefault();
      deleteSelected();
    }
  });
}
