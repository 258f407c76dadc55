// The map, drawn with Canvas 2D: the base, the tasks (locked, available or done), the
// dependencies as arrows, each UAV's route up to the round on screen, the UAVs on their
// legs, and the attention highlights. Canvas 2D rather than SVG because the animation
// redraws everything every frame, with up to a few hundred tasks and their arrows.
import { colour, positionAt, prerequisites } from './timeline.js';

const PAD = 24;
const TASK_RADIUS = 6;

export class MapView {
  constructor(canvas) {
    this.canvas = canvas;
    this.context = canvas.getContext('2d');
  }

  get size() {
    return this.canvas.width;
  }

  // Unit-square coordinates to canvas pixels (y grows upwards on the map).
  toCanvas([x, y]) {
    const s = this.size - 2 * PAD;
    return [PAD + x * s, this.size - PAD - y * s];
  }

  // A mouse event's position in unit-square coordinates, clamped to the square.
  toMap(event) {
    const rect = this.canvas.getBoundingClientRect();
    const scale = this.canvas.width / rect.width;
    const px = (event.clientX - rect.left) * scale;
    const py = (event.clientY - rect.top) * scale;
    const s = this.size - 2 * PAD;
    const clamp = (v) => Math.min(1, Math.max(0, v));
    return [clamp((px - PAD) / s), clamp((this.size - PAD - py) / s)];
  }

  // The node (0 for the base, a task id otherwise) under a map point, or null.
  nodeAt(instance, point) {
    const s = this.size - 2 * PAD;
    const near = (p) => Math.hypot(p[0] - point[0], p[1] - point[1]) * s <= TASK_RADIUS + 3;
    for (let k = instance.tasks.length - 1; k >= 0; k--) if (near(instance.tasks[k].pos)) return k + 1;
    return near(instance.base) ? 0 : null;
  }

  // view: {instance, line, compare, t, selected, highlights: [{node, weight}], history: [UAV][node]
  // PHA weights, messages: [node] a CGA channel's weighted messages, story: the round's moves and a waiting task (see roundStory), link: {from, to}}
  draw(view) {
    const { context: c, size } = this;
    c.clearRect(0, 0, size, size);
    c.strokeStyle = '#ddd';
    c.lineWidth = 1;
    c.strokeRect(PAD, PAD, size - 2 * PAD, size - 2 * PAD);
    const { instance } = view;
    if (!instance) return;
    const at = (node) => this.toCanvas(node === 0 ? instance.base : instance.tasks[node - 1].pos);
    const t = view.t ?? 0;
    const round = Math.floor(t);
    const done = view.line ? view.line.done[Math.min(round, view.line.rounds)] : new Map();
    const needs = prerequisites(instance);

    c.strokeStyle = '#9a9a9a';
    c.fillStyle = '#9a9a9a';
    for (const [a, b] of instance.dependencies) arrow(c, at(a), at(b));

    if (view.compare) this.routes(view.compare, t, [6, 4], 0.55);
    if (view.line) this.routes(view.line, t, [], 1);

    if (view.highlights && view.selected != null) {
      const from = at(view.selected);
      for (const { node, weight } of view.highlights) {
        const to = at(node);
        c.strokeStyle = `rgba(230, 120, 0, ${0.25 + 0.75 * weight})`;
        c.lineWidth = 1 + 5 * weight;
        c.beginPath();
        c.moveTo(from[0], from[1]);
        c.lineTo(to[0], to[1]);
        c.stroke();
      }
      c.lineWidth = 1;
    }

    // A CGA channel on the map: each task's weighted message as a green disc behind it,
    // its area in proportion to the largest.
    if (view.messages) {
      const max = Math.max(1e-9, ...view.messages.slice(1));
      c.fillStyle = '#6a9c52';
      instance.tasks.forEach((_, k) => {
        const share = view.messages[k + 1] / max;
        if (!(share > 0.01)) return;
        const [x, y] = at(k + 1);
        c.globalAlpha = 0.45;
        c.beginPath();
        c.arc(x, y, TASK_RADIUS + 12 * Math.sqrt(share), 0, 2 * Math.PI);
        c.fill();
      });
      c.globalAlpha = 1;
    }

    // History attention: each UAV's PHA weights as rings in its colour around the nodes it
    // has visited, stronger where it attends more.
    if (view.history) {
      view.history.forEach((weights, u) => {
        const max = Math.max(1e-9, ...weights);
        c.strokeStyle = colour(u);
        c.lineWidth = 4;
        weights.forEach((w, j) => {
          if (w / max < 0.02) return;
          const [x, y] = at(j);
          c.globalAlpha = 0.15 + 0.85 * (w / max);
          c.beginPath();
          c.arc(x, y, TASK_RADIUS + 5 + 4 * (u % 2), 0, 2 * Math.PI);
          c.stroke();
        });
      });
      c.globalAlpha = 1;
      c.lineWidth = 1;
    }

    instance.tasks.forEach((task, k) => {
      const id = k + 1;
      const [x, y] = this.toCanvas(task.pos);
      const by = done.get(id);
      const unlocked = needs[id].every((p) => done.has(p));
      c.beginPath();
      c.arc(x, y, TASK_RADIUS, 0, 2 * Math.PI);
      c.fillStyle = by !== undefined ? colour(by) : unlocked ? '#fff' : '#e2e2e2';
      c.strokeStyle = by !== undefined || unlocked ? '#222' : '#aaa';
      c.fill();
      c.stroke();
      if (id === view.selected) {
        c.beginPath();
        c.arc(x, y, TASK_RADIUS + 4, 0, 2 * Math.PI);
        c.strokeStyle = '#e67800';
        c.lineWidth = 2;
        c.stroke();
        c.lineWidth = 1;
      }
    });
    if (view.labels) {
      c.fillStyle = '#555';
      c.font = '10px system-ui, sans-serif';
      instance.tasks.forEach((task, k) => {
        const [x, y] = this.toCanvas(task.pos);
        c.fillText(String(k + 1), x + TASK_RADIUS + 1, y - TASK_RADIUS);
      });
    }

    const [bx, by] = at(0);
    c.fillStyle = view.selected === 0 ? '#e67800' : '#000';
    c.fillRect(bx - 8, by - 8, 16, 16);

    if (view.line) {
      instance.uavs.forEach((_, u) => {
        const [x, y] = this.toCanvas(positionAt(view.line, u, t));
        c.beginPath();
        c.moveTo(x, y - 9);
        c.lineTo(x + 7, y + 6);
        c.lineTo(x - 7, y + 6);
        c.closePath();
        c.fillStyle = colour(u);
        c.strokeStyle = '#fff';
        c.fill();
        c.stroke();
      });
    }

    // Step-through: the round's moves as arrows from each UAV to its node, and the task that
    // waits ringed, with dashed arrows from the prerequisites it waits for.
    if (view.story && view.line) {
      c.setLineDash([5, 4]);
      c.lineWidth = 2;
      for (const { uav, node } of view.story.moves) {
        c.strokeStyle = colour(uav);
        c.fillStyle = colour(uav);
        arrow(c, this.toCanvas(positionAt(view.line, uav, t)), at(node));
      }
      if (view.story.waits) {
        c.strokeStyle = '#111';
        c.fillStyle = '#111';
        for (const missing of view.story.waits.missing) arrow(c, at(missing), at(view.story.waits.task));
        c.setLineDash([]);
        const [x, y] = at(view.story.waits.task);
        c.beginPath();
        c.arc(x, y, TASK_RADIUS + 5, 0, 2 * Math.PI);
        c.stroke();
      }
      c.setLineDash([]);
      c.lineWidth = 1;
    }

    if (view.link) {
      c.strokeStyle = '#e67800';
      c.fillStyle = '#e67800';
      c.setLineDash([4, 3]);
      arrow(c, at(view.link.from), this.toCanvas(view.link.to));
      c.setLineDash([]);
    }
  }

  // Each UAV's route up to fractional round t.
  routes(line, t, dash, alpha) {
    const c = this.context;
    c.globalAlpha = alpha;
    c.setLineDash(dash);
    c.lineWidth = 2.5;
    for (let u = 0; u < line.positions[0].length; u++) {
      c.strokeStyle = colour(u);
      c.beginPath();
      const start = this.toCanvas(line.positions[0][u]);
      c.moveTo(start[0], start[1]);
      for (let r = 1; r <= Math.min(Math.floor(t), line.rounds); r++) {
        const p = this.toCanvas(line.positions[r][u]);
        c.lineTo(p[0], p[1]);
      }
      const p = this.toCanvas(positionAt(line, u, t));
      c.lineTo(p[0], p[1]);
      c.stroke();
    }
    c.setLineDash([]);
    c.lineWidth = 1;
    c.globalAlpha = 1;
  }
}

// An arrow from a to b that stops at b's circle.
function arrow(c, a, b) {
  const dx = b[0] - a[0];
  const dy = b[1] - a[1];
  const length = Math.hypot(dx, dy);
  if (length < 1e-6) return;
  const ux = dx / length;
  const uy = dy / length;
  const end = [b[0] - ux * (TASK_RADIUS + 1), b[1] - uy * (TASK_RADIUS + 1)];
  c.beginPath();
  c.moveTo(a[0] + ux * TASK_RADIUS, a[1] + uy * TASK_RADIUS);
  c.lineTo(end[0], end[1]);
  c.stroke();
  c.beginPath();
  c.moveTo(end[0], end[1]);
  c.lineTo(end[0] - ux * 7 - uy * 3.5, end[1] - uy * 7 + ux * 3.5);
  c.lineTo(end[0] - ux * 7 + uy * 3.5, end[1] - uy * 7 - ux * 3.5);
  c.closePath();
  c.fill();
}
