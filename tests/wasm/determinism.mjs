// Compares the generator and the greedy policy compiled to wasm with the native `c2t`
// command line, byte for byte: the same seed must give the same instance and the same
// plan on both. Usage: node tests/wasm/determinism.mjs PROBE.wasm PATH/TO/c2t
import { readFileSync, mkdtempSync, writeFileSync } from 'node:fs';
import { execFileSync } from 'node:child_process';
import { tmpdir } from 'node:os';
import { join } from 'node:path';

const [probePath, c2t] = process.argv.slice(2);
const { instance } = await WebAssembly.instantiate(readFileSync(probePath), {});
const wasm = instance.exports;
const STRUCTURES = ['mixed', 'divergent', 'convergent', 'long-chain'];

function read(length) {
  return new TextDecoder().decode(new Uint8Array(wasm.memory.buffer, wasm.output_ptr(), length));
}

const cases = [];
for (const [s, tasks, uavs, range] of [[0, 20, 2, 1.8], [1, 120, 4, 2.0], [2, 120, 4, 2.0], [3, 120, 4, 2.0], [0, 200, 6, 1.8], [0, 1, 1, 0.5], [1, 57, 3, 0.9]]) {
  for (const seed of [0n, 126n, 18446744073709551615n]) cases.push({ s, tasks, uavs, range, seed });
}

const dir = mkdtempSync(join(tmpdir(), 'c2t-wasm-'));
let passed = 0, failed = 0;
for (const { s, tasks, uavs, range, seed } of cases) {
  const label = `${STRUCTURES[s]} T${tasks}U${uavs} range ${range} seed ${seed}`;
  const args = ['generate', '--structure', STRUCTURES[s], '--tasks', `${tasks}`, '--uavs', `${uavs}`, '--range', `${range}`, '--seed', `${seed}`];
  const nativeInstance = execFileSync(c2t, args, { stdio: ['ignore', 'pipe', 'ignore'] }).toString();
  const wasmInstance = read(wasm.generate_instance(s, tasks, uavs, range, seed));
  const file = join(dir, 'instance.json');
  writeFileSync(file, nativeInstance);
  const nativePlan = execFileSync(c2t, ['solve', file, '--solver', 'greedy'], { stdio: ['ignore', 'pipe', 'ignore'] }).toString();
  const wasmPlan = read(wasm.greedy_plan(s, tasks, uavs, range, seed));
  if (nativeInstance === wasmInstance && nativePlan === wasmPlan) {
    passed++;
  } else {
    failed++;
    console.log(`FAIL ${label}: instance ${nativeInstance === wasmInstance ? 'same' : 'differs'}, plan ${nativePlan === wasmPlan ? 'same' : 'differs'}`);
  }
}
console.log(`wasm: ${passed} passed, ${failed} failed`);
process.exit(failed === 0 ? 0 : 1);
