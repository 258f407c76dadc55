// Pictures to take away: the map at the round on screen, with a caption (the instance, the
// plan, the round, the ATCR so far and in the end) and the UAVs' colours, as PNG or SVG.
// Both draw through the map's own drawing code: PNG on a canvas, SVG on SvgContext, which
// records the few Canvas 2D calls the map makes as SVG elements.
import { MapView } from './map.js';
import { colour } from './timeline.js';

const CAPTION = 104;

// The subset of CanvasRenderingContext2D that MapView and the caption use, writing SVG.
// Paths hold straight segments and whole circles, the only shapes the map draws.
export class SvgContext {
  constructor(width, height) {
    this.width = width;
    this.height = height;
    this.parts = [];
    this.fillStyle = '#000';
    this.strokeStyle = '#000';
    this.lineWidth = 1;
    this.globalAlpha = 1;
    this.font = '10px sans-serif';
    this.dash = [];
    this.path = [];
  }

  setLineDash(dash) {
    this.dash = [...dash];
  }

  beginPath() {
    this.path = [];
  }

  moveTo(x, y) {
    this.path.push(`M${n(x)} ${n(y)}`);
  }

  lineTo(x, y) {
    this.path.push(`L${n(x)} ${n(y)}`);
  }

  closePath() {
    this.path.push('Z');
  }

  arc(x, y, r) {
    this.path.push({ circle: [x, y, r] });
  }

  // A fill followed by a stroke of the same path (the map's tasks and UAVs) makes one
  // element with both, as the canvas shows one shape.
  fill() {
    const alpha = this.globalAlpha < 1 ? ` opacity="${n(this.globalAlpha)}"` : '';
    const start = this.parts.length;
    for (const shape of this.shapes()) this.parts.push({ shape, fill: attr(this.fillStyle), stroke: null, alpha });
    this.filled = { path: this.path, length: this.path.length, start };
  }

  stroke() {
    const stroke = `stroke="${attr(this.strokeStyle)}" stroke-width="${n(this.lineWidth)}"${this.dash.length ? ` stroke-dasharray="${this.dash.join(' ')}"` : ''}`;
    const filled = this.filled;
    if (filled && filled.path === this.path && filled.length === this.path.length) {
      for (let k = filled.start; k < this.parts.length; k++) this.parts[k].stroke = stroke;
    } else {
      const alpha = this.globalAlpha < 1 ? ` opacity="${n(this.globalAlpha)}"` : '';
      for (const shape of this.shapes()) this.parts.push({ shape, fill: null, stroke, alpha });
    }
    this.filled = null;
  }

  // The current path as SVG shapes: a circle per arc, one path for the segments.
  shapes() {
    const shapes = [];
    for (const p of this.path) {
      if (typeof p !== 'string') shapes.push(`<circle cx="${n(p.circle[0])}" cy="${n(p.circle[1])}" r="${n(p.circle[2])}"`);
    }
    const segments = this.path.filter((p) => typeof p === 'string');
    if (segments.length) shapes.push(`<path d="${segments.join('')}"`);
    return shapes;
  }

  fillRect(x, y, w, h) {
    this.parts.push(`<rect x="${n(x)}" y="${n(y)}" width="${n(w)}" height="${n(h)}" fill="${attr(this.fillStyle)}"/>`);
  }

  strokeRect(x, y, w, h) {
    this.parts.push(`<rect x="${n(x)}" y="${n(y)}" width="${n(w)}" height="${n(h)}" fill="none" stroke="${attr(this.strokeStyle)}" stroke-width="${n(this.lineWidth)}"/>`);
  }

  clearRect(x, y, w, h) {
    this.parts.push(`<rect x="${n(x)}" y="${n(y)}" width="${n(w)}" height="${n(h)}" fill="#fff"/>`);
  }

  fillText(text, x, y) {
    const size = /(\d+(?:\.\d+)?)px/.exec(this.font)?.[1] ?? '10';
    const weight = /\bbold\b/.test(this.font) ? ' font-weight="bold"' : '';
    this.parts.push(`<text x="${n(x)}" y="${n(y)}" font-size="${size}" font-family="system-ui, sans-serif"${weight} fill="${attr(this.fillStyle)}">${escape(text)}</text>`);
  }

  svg() {
    const element = (part) => (typeof part === 'string'
      ? part
      : `${part.shape} fill="${part.fill ?? 'none'}" ${part.stroke ?? 'stroke="none"'}${part.alpha}/>`);
    const body = this.parts.map(element).join('\n');
    return `<?xml version="1.0" encoding="UTF-8"?>\n<svg xmlns="http://www.w3.org/2000/svg" width="${this.width}" height="${this.height}" viewBox="0 0 ${this.width} ${this.height}">\n${body}\n</svg>\n`;
  }
}

const n = (x) => String(Math.round(x * 100) / 100);
const escape = (text) => String(text).replace(/&/g, '&amp;').replace(/</g, '&lt;').replace(/>/g, '&gt;');
const attr = (text) => escape(text).replace(/"/g, '&quot;');

// The caption's lines for the map `view` shows: what the instance is, whose plan, which
// round, and the ATCR of the tasks done so far and at the end.
export function captionLines(view, label) {
  const { instance, line } = view;
  const name = instance.name || 'instance';
  const head = `${name}: ${instance.tasks.length} tasks, ${instance.uavs.length} UAVs`;
  if (!line) return [head, 'No plan yet.'];
  const round = Math.min(line.rounds, Math.max(0, Math.floor(view.t ?? 0)));
  const total = instance.tasks.reduce((sum, task) => sum + task.reward, 0) || 1;
  const atcr = (done) => (100 * [...done.keys()].reduce((sum, id) => sum + instance.tasks[id - 1].reward, 0)) / total;
  const now = line.done[round];
  const end = line.done[line.rounds];
  return [
    head,
    `${label}, round ${round} of ${line.rounds}: ${now.size} tasks done, ATCR ${atcr(now).toFixed(2)}%`
      + ` (the whole plan: ${end.size} tasks, ATCR ${atcr(end).toFixed(2)}%)`,
  ];
}

// Draws the map and its caption on a 2D context of size × (size + CAPTION).
function drawPicture(context, size, view, label) {
  context.fillStyle = '#fff';
  context.fillRect(0, 0, size, size + CAPTION);
  const canvas = { width: size, height: size + CAPTION, getContext: () => context };
  new MapView(canvas).draw(view);
  const [head, detail] = captionLines(view, label);
  context.fillStyle = '#111';
  context.font = 'bold 16px system-ui, sans-serif';
  context.fillText(head, 24, size + 18);
  context.font = '13px system-ui, sans-serif';
  context.fillText(detail, 24, size + 40);
  let x = 24;
  context.font = '12px system-ui, sans-serif';
  view.instance.uavs.forEach((_, u) => {
    context.fillStyle = colour(u);
    context.fillRect(x, size + 54, 14, 14);
    context.fillStyle = '#111';
    context.fillText(`UAV ${u}`, x + 18, size + 66);
    x += 70;
  });
  context.fillStyle = '#555';
  context.fillText('Square: the base. Circles: tasks (grey: locked; filled: done, in the colour of its UAV). Arrows: prerequisites.', 24, size + 90);
}

// The picture as SVG text.
export function pictureSvg(view, label, size) {
  const context = new SvgContext(size, size + CAPTION);
  drawPicture(context, size, view, label);
  return context.svg();
}

// The picture as a PNG blob.
export function picturePng(view, label, size) {
  const canvas = document.createElement('canvas');
  canvas.width = size;
  canvas.height = size + CAPTION;
  drawPicture(canvas.getContext('2d'), size, view, label);
  return new Promise((resolve, reject) => {
    canvas.toBlob((blob) => (blob ? resolve(blob) : reject(new Error('the browser could not encode the PNG'))), 'image/png');
  });
}

// The whole plan played from round 0 to its end as a WebM video, each frame drawn as the
// pictures are, `framesPerRound` frames a round at `fps` frames a second. The browser
// records in real time, so this takes (rounds × framesPerRound / fps) seconds; `progress`
// hears of each round drawn.
export async function animationWebm(view, label, size, progress = () => {}, { framesPerRound = 4, fps = 12 } = {}) {
  if (!view.line) throw new Error('there is no plan to animate');
  const type = typeof MediaRecorder === 'undefined'
    ? null
    : ['video/webm;codecs=vp9', 'video/webm;codecs=vp8', 'video/webm'].find((t) => MediaRecorder.isTypeSupported(t));
  if (!type) throw new Error('this browser cannot record WebM video');
  const canvas = document.createElement('canvas');
  canvas.width = size;
  canvas.height = size + CAPTION;
  const context = canvas.getContext('2d');
  const stream = canvas.captureStream(0);
  const [track] = stream.getVideoTracks();
  const recorder = new MediaRecorder(stream, { mimeType: type });
  const chunks = [];
  recorder.ondataavailable = (event) => {
    if (event.data.size) chunks.push(event.data);
  };
  const stopped = new Promise((resolve, reject) => {
    recorder.onstop = resolve;
    recorder.onerror = (event) => reject(event.error ?? new Error('the recording failed'));
  });
  recorder.start();
  const frames = view.line.rounds * framesPerRound;
  for (let k = 0; k <= frames; k++) {
    drawPicture(context, size, { ...view, t: k / framesPerRound, selected: null, highlights: null }, label);
    track.requestFrame();
    if (k % framesPerRound === 0) progress(k / framesPerRound, view.line.rounds);
    await new Promise((resolve) => setTimeout(resolve, 1000 / fps));
  }
  recorder.stop();
  await stopped;
  track.stop();
  return new Blob(chunks, { type: 'video/webm' });
}
