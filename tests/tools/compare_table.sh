#!/bin/sh
# compare_table.sh - runs `terrascene compare` on the four developable test
# surfaces and on the sample (samples/hilla), and prints the markdown table
# of the README section "Does flattening help?".  GPL-2.0-or-later.
#
#   sh tests/tools/compare_table.sh [OUTDIR]      (default out/compare)
#
# TERRASCENE_BIN overrides build/terrascene.  The SNR renders use the
# sample's corn texture when it is there, else the built-in procedural one.
# Each run's folder (OUTDIR/<case>/) keeps its figures, metrics.csv,
# summary.md/json and OBJs.
set -eu
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
BIN=${TERRASCENE_BIN:-$ROOT/build/terrascene}
OUT=${1:-$ROOT/out/compare}
PY=${PYTHON:-/usr/bin/python3}
SAMPLE=$ROOT/samples/hilla
TEX=
if [ -f "$SAMPLE/textures/corn.png" ]; then TEX="--texture $SAMPLE/textures/corn.png"; fi
mkdir -p "$OUT"
for s in ridge cylinder cone three-triangles; do
    # shellcheck disable=SC2086
    "$BIN" compare --quiet --synthetic "$s" $TEX -o "$OUT/$s" >&2
done
if [ -f "$SAMPLE/parcels.gpkg" ]; then
    # shellcheck disable=SC2086
    "$BIN" compare --quiet --parcels "$SAMPLE/parcels.gpkg" --elevation "$SAMPLE/elevation.gpkg" \
        --textures "$SAMPLE/textures.csv" $TEX -o "$OUT/sample" >&2
fi
"$PY" - "$OUT" <<'EOF'
import csv, json, math, os, sys
out = sys.argv[1]

def snr(js, key, m):
    v = js.get(key, {}).get(m)
    if v is None:
        return "n/a"
    ident = js.get({"snr_rms": "snr_identical", "snr_rms_closeup": "snr_closeup_identical",
                    "snr_rms_steep_quarter": "snr_steep_quarter_identical"}
                   .get(key, ""), {}).get(m, False)
    return ("&ge; %.0f (identical)" % v) if ident else ("%.3f" % v)

rows = []
names = {"ridge": "ridge, two 40&deg; faces", "cylinder": "cylinder section, slopes to 70&deg;",
         "cone": "cone sector, 35&deg; slopes", "three-triangles": "three triangles, different heights"}
for s in ("ridge", "cylinder", "cone", "three-triangles"):
    js = json.load(open(os.path.join(out, s, "summary.json")))
    rows.append((names[s], "exact unfolding", snr(js, "snr_rms", "flatten"),
                 snr(js, "snr_rms", "projection"), "%.4f" % js["l2_stretch"]["flatten"],
                 "%.4f" % js["l2_stretch"]["projection"]))
p = os.path.join(out, "sample", "summary.json")
if os.path.exists(p):
    js = json.load(open(p))
    ref = "converged ARAP map (%d it.)" % js["snr_reference"]["refine"]
    rows.append(("sample (samples/hilla), all %d parcels" % js["parcels"], ref,
                 snr(js, "snr_rms", "flatten"), snr(js, "snr_rms", "projection"),
                 "%.4f" % js["l2_stretch"]["flatten"], "%.4f" % js["l2_stretch"]["projection"]))
    # the steepest quarter: pooled L2 from metrics.csv (area-weighted, as the scene's)
    met = list(csv.DictReader(open(os.path.join(out, "sample", "metrics.csv"))))
    met = [r for r in met if r["mean_slope_deg"]]
    met.sort(key=lambda r: -float(r["mean_slope_deg"]))
    q = met[: (len(met) + 3) // 4]
    def pooled(m):
        a = sum(float(r["surface_area_m2"]) for r in q)
        return math.sqrt(sum(float(r["surface_area_m2"]) * float(r[m + "_l2"]) ** 2 for r in q) / a)
    if "snr_rms_steep_quarter" in js:
        rows.append(("sample, steepest quarter (%d parcels, mean slope &ge; %.1f&deg;)"
                     % (js["steep_quarter"]["parcels"], js["steep_quarter"]["min_mean_slope_deg"]),
                     ref, snr(js, "snr_rms_steep_quarter", "flatten"),
                     snr(js, "snr_rms_steep_quarter", "projection"),
                     "%.4f" % pooled("flatten"), "%.4f" % pooled("projection")))
    if "snr_rms_closeup" in js:
        fid = js["steepest_parcel"]["fid"]
        r = [x for x in met if int(x["fid"]) == fid][0]
        rows.append(("sample, close-up of the steepest parcel (fid %d, %.1f&deg;)"
                     % (fid, js["steepest_parcel"]["mean_slope_deg"]), ref,
                     snr(js, "snr_rms_closeup", "flatten"), snr(js, "snr_rms_closeup", "projection"),
                     "%.4f" % float(r["flatten_l2"]), "%.4f" % float(r["projection_l2"])))
rows.append(("seed paper (one close-up, Figure 9)", "not stated", "2.445", "2.407", "n/a", "n/a"))
print("| surface | SNR reference | SNR_rms flatten | SNR_rms projection | L2 stretch flatten | L2 stretch projection |")
print("|---|---|---:|---:|---:|---:|")
for r in rows:
    print("| " + " | ".join(r) + " |")
EOF
