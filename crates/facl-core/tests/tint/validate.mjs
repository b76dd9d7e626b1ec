// Validates WGSL kernels with Dawn's Tint compiler (the WGSL front end of Chrome's WebGPU), on
// Dawn's null backend: no GPU needed, and the full WGSL validation runs (uniformity analysis
// included) when the shader module and its compute pipeline are created.
//
//   node tests/tint/validate.mjs DIR
//
// Validates every DIR/*.wgsl in name order (entry point `main`), on a device with the adapter's
// full limits (as the engine requests them). Prints one line per kernel, "ok NAME" or
// "FAIL NAME" followed by Tint's messages, then a summary line
// `tint: {"validated": N, "failed": F}`. Exit status: 0 if every kernel passed, 1 if any
// failed, 3 if the `webgpu` package (dawn.node) is not installed (`npm install` in tests/tint).

import { readdirSync, readFileSync } from 'node:fs';
import { join } from 'node:path';
import { createRequire } from 'node:module';

const require = createRequire(import.meta.url);
let webgpu;
try {
  webgpu = require('webgpu');
} catch (e) {
  console.error(`webgpu package missing (run npm install in tests/tint): ${e.message}`);
  process.exit(3);
}

const dir = process.argv[2];
if (!dir) {
  console.error('usage: node validate.mjs DIR');
  process.exit(2);
}

Object.assign(globalThis, webgpu.globals);
const gpu = webgpu.create(['backend=null']);
const adapter = await gpu.requestAdapter();
if (!adapter) {
  console.error('Dawn found no null-backend adapter');
  process.exit(2);
}
const requiredLimits = {};
for (const key in adapter.limits) {
  const value = adapter.limits[key];
  if (typeof value === 'number') requiredLimits[key] = value;
}
// The kernels that sum by subgroups declare `enable subgroups;`, which needs the feature.
const device = await adapter.requestDevice({ requiredLimits, requiredFeatures: ['subgroups'] });
let lost = null;
device.lost.then((info) => { lost = info; });
let uncaptured = [];
device.addEventListener('uncapturederror', (event) => uncaptured.push(event.error.message));

const files = readdirSync(dir).filter((f) => f.endsWith('.wgsl')).sort();
let validated = 0;
let failed = 0;
for (const file of files) {
  const code = readFileSync(join(dir, file), 'utf8');
  const messages = [];
  let errors = 0;
  device.pushErrorScope('internal');
  device.pushErrorScope('validation');
  const module = device.createShaderModule({ code, label: file });
  const info = await module.getCompilationInfo();
  for (const m of info.messages) {
    // Errors, and the notes that explain them (a uniformity error names where the
    // non-uniformity comes from); warnings alone do not fail a kernel.
    messages.push(`${m.lineNum}:${m.linePos} ${m.type}: ${m.message}`);
    if (m.type === 'error') errors += 1;
  }
  device.createComputePipeline({ label: file, layout: 'auto', compute: { module, entryPoint: 'main' } });
  // A module that does not compile also fails the pipeline; its compilation messages say why.
  const compiled = errors === 0;
  for (const scope of ['validation', 'internal']) {
    const error = await device.popErrorScope();
    if (error && compiled) {
      messages.push(`${scope}: ${error.message}`);
      errors += 1;
    }
  }
  for (const message of uncaptured) {
    messages.push(`uncaptured: ${message}`);
    errors += 1;
  }
  uncaptured = [];
  if (lost) {
    messages.push(`device lost: ${lost.message}`);
    errors += 1;
  }
  validated += 1;
  if (errors > 0) {
    failed += 1;
    console.log(`FAIL ${file}`);
    for (const m of messages) console.log(`  ${m.replaceAll('\n', '\n  ')}`);
  } else {
    console.log(`ok ${file}`);
    for (const m of messages) console.log(`  ${m.replaceAll('\n', '\n  ')}`);
  }
  if (lost) break;
}
console.log(`tint: ${JSON.stringify({ validated, failed })}`);
device.destroy();
process.exit(failed === 0 && validated === files.length ? 0 : 1);
