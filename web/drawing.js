// The map as an editor and a pointer: clicks select, add and move tasks, shift-drags link
// them, pointing says why a task is or is not taken; every edit goes through the core's
// check (see state.js's `editInstance`).
import * as edit from './editor.js';
import { drawMap, renderAll, renderWhy } from './render.js';
import { editInstance, editing, mapView, say, screen, work } from './state.js';

export function onPointerDown(event) {
  if (!work.instance) return;
  const point = mapView.toMap(event);
  const node = mapView.nodeAt(work.instance, point);
  if (!editing()) {
    screen.selected = node;
    renderAll();
    return;
  }
  mapView.canvas.setPointerCapture(event.pointerId);
  if (event.shiftKey && node) {
    screen.drag = { kind: 'link', from: node, to: point };
  } else if (node != null) {
    screen.drag = { kind: 'move', node, moved: false };
    screen.selected = node;
  } else {
    const added = editInstance(edit.addTask(work.instance, point), null);
    if (added) {
      screen.selected = work.instance.tasks.length;
      say(`Added task ${screen.selected}.`);
    }
  }
  renderAll();
}

export function onPointerMove(event) {
  const drag = screen.drag;
  if (!drag) {
    if (!work.instance) return;
    const node = mapView.nodeAt(work.instance, mapView.toMap(event));
    if (node !== screen.hover) {
      screen.hover = node;
      renderWhy();
    }
    return;
  }
  const point = mapView.toMap(event);
  if (drag.kind === 'link') drag.to = point;
  else {
    drag.moved = true;
    screen.preview = edit.moveNode(work.instance, drag.node, point);
  }
  drawMap();
}

export function onPointerUp(event) {
  const drag = screen.drag;
  screen.drag = null;
  if (!drag) return;
  if (drag.kind === 'link') {
    const target = mapView.nodeAt(work.instance, mapView.toMap(event));
    if (target && target !== drag.from) {
      const { instance, added } = edit.toggleDependency(work.instance, drag.from, target);
      editInstance(instance, added ? `Task ${target} now needs task ${drag.from} first.` : `Removed the dependency ${drag.from} → ${target}.`);
    } else if (target === 0) say('The base takes no part in dependencies.', 'error');
  } else if (drag.moved && screen.preview) {
    const moved = screen.preview;
    screen.preview = null;
    editInstance(moved, drag.node === 0 ? 'Moved the base.' : `Moved task ${drag.node}.`);
  }
  screen.preview = null;
  renderAll();
}

export function deleteSelected() {
  if (!editing()) return say('Turn on edit mode (E) to delete tasks.');
  if (!screen.selected) return say('Select a task first.');
  const id = screen.selected;
  if (editInstance(edit.deleteTask(work.instance, id), `Deleted task ${id}.`)) screen.selected = null;
  renderAll();
}
