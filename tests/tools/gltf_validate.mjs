// gltf_validate.mjs - run the Khronos glTF Validator (npm gltf-validator,
// installed under core/web/node_modules by `make web-deps`) on one .glb or
// .gltf file; prints the report's issue counts and messages as one JSON
// object.  Test tool only.  Usage: node gltf_validate.mjs FILE
import { createRequire } from 'module';
import fs from 'fs';
import path from 'path';
import { fileURLToPath } from 'url';

const here = path.dirname(fileURLToPath(import.meta.url));
const require = createRequire(path.join(here, '../../core/web/package.json'));
const validator = require('gltf-validator');

const file = process.argv[2];
const data = new Uint8Array(fs.readFileSync(file));
const report = await validator.validateBytes(data, {
    uri: path.basename(file),
    maxIssues: 1000,
    externalResourceFunction: (uri) =>
        new Promise((resolve, reject) => {
            fs.readFile(path.join(path.dirname(file), decodeURIComponent(uri)), (err, d) => {
                if (err) reject(err.toString());
                else resolve(new Uint8Array(d));
            });
        }),
});
const out = {
    numErrors: report.issues.numErrors,
    numWarnings: report.issues.numWarnings,
    numInfos: report.issues.numInfos,
    numHints: report.issues.numHints,
    messages: report.issues.messages.map((m) => ({ code: m.code, severity: m.severity, message: m.message, pointer: m.pointer })),
    info: report.info,
};
console.log(JSON.stringify(out));
