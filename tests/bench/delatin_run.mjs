// delatin_run.mjs - bench-only reference: Delatin (npm delatin 0.2.0,
// Garland & Heckbert greedy insertion in JavaScript) on a raw float32 grid.
// usage: node delatin_run.mjs DELATIN_INDEX_JS GRID.f32 W H MAX_ERROR
// prints: triangles N / vertices N / max_error E / seconds S (wall) /
// cpu_seconds S (user + system of the process) / rss_mb M
// GPL-2.0-or-later (this driver; Delatin itself is ISC, installed under build/npm).
import { readFileSync } from "fs";
import { pathToFileURL } from "url";

const [lib, grid, ws, hs, es] = process.argv.slice(2);
const { default: Delatin } = await import(pathToFileURL(lib).href);
const w = parseInt(ws, 10), h = parseInt(hs, 10), maxError = parseFloat(es);
const buf = readFileSync(grid);
const data = new Float32Array(buf.buffer, buf.byteOffset, w * h);
const c0 = process.cpuUsage();
const t0 = process.hrtime.bigint();
const tin = new Delatin(data, w, h);
tin.run(maxError);
const t1 = process.hrtime.bigint();
const c1 = process.cpuUsage(c0);
console.log("triangles " + tin.triangles.length / 3);
console.log("vertices " + tin.coords.length / 2);
console.log("max_error " + tin.getMaxError());
console.log("seconds " + Number(t1 - t0) / 1e9);
console.log("cpu_seconds " + (c1.user + c1.system) / 1e6);
console.log("rss_mb " + process.memoryUsage().rss / 1048576);
