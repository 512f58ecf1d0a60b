#!/bin/sh
# make demo: run terrascene on the sample data set (samples/hilla) into out/.
# POSIX sh, run from the repository root.  GPL-2.0-or-later.
#
# For now the demo is the texture selection: each parcel's dominant
# vegetation and the texture chosen for it, as JSON.  The renderer extends
# this script to render the sample once `terrascene render` exists.
set -eu

TRS=${TRS:-build/terrascene}
S=samples/hilla
OUT=${OUT:-out}

if [ ! -x "$TRS" ]; then
    echo "demo: $TRS not found; run make first" >&2
    exit 1
fi
mkdir -p "$OUT"

# select: one JSON object on stdout; progress and messages on stderr
if ! "$TRS" select --json \
        --parcels "$S/parcels.gpkg:parcels" \
        --veg corn,wheat,barley,unused \
        --textures "$S/textures.csv" \
        > "$OUT/selection.json.tmp"; then
    rm -f "$OUT/selection.json.tmp"
    echo "demo: terrascene select failed on $S (see the message above)" >&2
    exit 1
fi
mv "$OUT/selection.json.tmp" "$OUT/selection.json"

n=$(grep -o '"fid"' "$OUT/selection.json" | wc -l | tr -d ' ')
echo "demo: wrote $OUT/selection.json: texture selection for $n parcels of $S/parcels.gpkg"
