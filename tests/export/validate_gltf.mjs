// Validates a .glb with the Khronos glTF-Validator (npm gltf-validator) and prints its report
// as JSON: {errors, warnings, infos, messages: [{code, severity, pointer, message}]}.
import { readFileSync } from 'node:fs';
import validator from 'gltf-validator';

const path = process.argv[2];
const bytes = new Uint8Array(readFileSync(path));
const report = await validator.validateBytes(bytes, { maxIssues: 200 });
const out = {
  errors: report.issues.numErrors,
  warnings: report.issues.numWarnings,
  infos: report.issues.numInfos,
  messages: report.issues.messages.map((m) => ({ code: m.code, severity: m.severity, pointer: m.pointer, message: m.message })),
  animations: report.info ? report.info.animationCount : -1,
  skins: report.info ? report.info.skinCount : -1,
};
console.log(JSON.stringify(out));
