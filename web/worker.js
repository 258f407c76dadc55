// The planning worker: every solver runs here, off the page's thread, so that a long
// search or a model on the CPU never freezes the page. It holds the loaded models and
// answers the page's requests, one message each:
//   {id, type: 'load-model', url, backend: 'auto' | 'cpu'}  -> {backend, header}
//   {id, type: 'plan-model', url, instance, options, searchMs} -> {plan, trace, report, source, inspection}
//   {id, type: 'solve', instance, request}                   -> {plan, trace, report}
// With `searchMs` above 0 the search then improves the model's plan for that long (the
// product the project recommends: the model's plan as the search's start); the result's
// `source` is then {kind: 'search', from: the model's source, modelReport}, and there is no
// inspection (the page asks for it without the search). Results carry
// `planningMs`, the time the solver itself took. Replies are
// {id, ok: true, result} or {id, ok: false, error}; on the way it may
// post {id, progress: {...}}.
//
// The solvers without a network come from the core's small build (pkg/core/); the
// network's build (pkg/, with burn) is fetched, with its download shown, only when a model
// is first asked for.
import init, { solve } from '../pkg/core/c2t_web.js';

// Deep enough that a panic's stack (printed by console_error_panic_hook) reaches our code.
Error.stackTraceLimit = 60;

const ready = init();
const planners = new Map(); // url -> Promise<Planner>
let network = null; // Promise of the network's module, once asked for

// The network's module, initialized from its wasm fetched with progress.
function networkModule(progress) {
  if (!network) {
    network = (async () => {
      const module = await import('../pkg/c2t_web.js');
      const url = new URL('../pkg/c2t_web_bg.wasm', import.meta.url).href;
      const bytes = await fetchBytes(url, (p) => progress({ ...p, phase: 'code' }));
      await module.default({ module_or_path: bytes });
      return module;
    })();
    // A failed load is not remembered, so that the next request tries again.
    network.catch(() => {
      network = null;
    });
  }
  return network;
}

// WebGPU only where the browser really gives an adapter; otherwise the CPU backend.
async function webgpuAvailable() {
  if (!self.navigator?.gpu) return false;
  try {
    return (await self.navigator.gpu.requestAdapter()) !== null;
  } catch {
    return false;
  }
}

// Fetches a file (a model, or the network's wasm), reporting how much of it has arrived.
async function fetchBytes(url, progress) {
  const response = await fetch(url);
  if (!response.ok) throw new Error(`${url}: the server answered ${response.status} ${response.statusText}`);
  // A compressed reply's Content-Length counts compressed bytes, while the stream gives the
  // file's own: `c2t serve` names the file's size then, and without it the total is unknown.
  const size = response.headers.get('Content-Encoding') ? response.headers.get('X-Uncompressed-Length') : response.headers.get('Content-Length');
  const total = Number(size) || 0;
  if (!response.body) return new Uint8Array(await response.arrayBuffer());
  const reader = response.body.getReader();
  const chunks = [];
  let loaded = 0;
  for (;;) {
    const { done, value } = await reader.read();
    if (done) break;
    chunks.push(value);
    loaded += value.length;
    progress({ phase: 'download', loaded, total });
  }
  const bytes = new Uint8Array(loaded);
  let at = 0;
  for (const chunk of chunks) {
    bytes.set(chunk, at);
    at += chunk.length;
  }
  return bytes;
}

function planner(url, backend, progress) {
  if (!planners.has(url)) {
    const loading = (async () => {
      await ready;
      const { Planner } = await networkModule(progress);
      const bytes = await fetchBytes(url, progress);
      const webgpu = backend !== 'cpu' && (await webgpuAvailable());
      progress({ phase: 'load', webgpu });
      return Planner.load(bytes, webgpu);
    })();
    // A failed load is not remembered, so that the next request tries again.
    loading.catch(() => planners.delete(url));
    planners.set(url, loading);
  }
  return planners.get(url);
}

async function handle(message, progress) {
  await ready;
  switch (message.type) {
    case 'load-model': {
      const model = await planner(message.url, message.backend, progress);
      return { backend: model.backend, header: model.header };
    }
    case 'plan-model': {
      const model = await planner(message.url, message.backend, progress);
      progress({ phase: 'plan', backend: model.backend });
      const started = performance.now();
      const planned = await model.plan(message.instance, message.options);
      let result = planned;
      if (message.searchMs > 0) {
        const request = { solver: 'search', seed: 0, timeLimitMs: message.searchMs, start: planned.plan };
        result = solve(message.instance, request, (p) => progress({ phase: 'search', ...p }));
        result.source = { kind: 'search', from: planned.source, modelReport: planned.report };
      }
      result.planningMs = performance.now() - started;
      result.backend = model.backend;
      return result;
    }
    case 'solve': {
      const started = performance.now();
      const result = solve(message.instance, message.request, (p) => progress({ phase: 'search', ...p }));
      result.planningMs = performance.now() - started;
      return result;
    }
    default:
      throw new Error(`unknown request ${JSON.stringify(message.type)}`);
  }
}

self.onmessage = async ({ data }) => {
  const progress = (p) => self.postMessage({ id: data.id, progress: p });
  try {
    const result = await handle(data, progress);
    self.postMessage({ id: data.id, ok: true, result });
  } catch (error) {
    self.postMessage({ id: data.id, ok: false, error: error?.message ?? String(error) });
  }
};
