#!/bin/sh
# make demo: run terrascene on the sample data set (samples/hilla) into out/.
# POSIX sh, run from the repository root.  GPL-2.0-or-later.
#
# It writes out/selection.json (each parcel's dominant vegetation and
# texture), out/view1..3.png (the textured scene from three viewpoints) and
# out/compare_ridge/ (flattening vs. projection on a developable ridge), and
# on the steep sample (samples/steep: fields on 20-40 degree slopes)
# out/steep_view.png (the default camera), out/compare_steep/ and
# out/steep_closeup.png (its steepest parcel, projection beside flattening,
# with their L2 and Linf stretch).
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

# render: the sample from three viewpoints (like the seed paper's Figure 10):
# the default oblique view from the south-south-west, a steeper one from the
# east, and a low one along the canal from the north; flattened texture
# coordinates, sun shadows, parcel outlines, exaggeration 2
S_IN="--parcels $S/parcels.gpkg:parcels --veg corn,wheat,barley,unused --elevation $S/elevation.gpkg --textures $S/textures.csv"
i=0
for view in "200 55" "100 40" "350 70"; do
    i=$((i + 1))
    set -- $view
    # shellcheck disable=SC2086
    if ! "$TRS" render $S_IN --quiet --azimuth "$1" --tilt "$2" --exaggeration 2 --shadows --outlines \
            --width 1280 --height 800 --spp 4 -o "$OUT/view$i.png.tmp.png" --stats 2> "$OUT/view$i.stats"; then
        cat "$OUT/view$i.stats" >&2
        rm -f "$OUT/view$i.png.tmp.png"
        echo "demo: terrascene render failed for view $i (azimuth $1, tilt $2)" >&2
        exit 1
    fi
    mv "$OUT/view$i.png.tmp.png" "$OUT/view$i.png"
    echo "demo: wrote $OUT/view$i.png (azimuth $1, tilt $2): $(tail -n 1 "$OUT/view$i.stats")"
done

# compare: flattening vs. top-down projection on a developable test surface
# (a ridge with two 40-degree faces) whose exact unfolding is the reference
if ! "$TRS" compare --quiet --synthetic ridge -o "$OUT/compare_ridge" > /dev/null; then
    echo "demo: terrascene compare --synthetic ridge failed" >&2
    exit 1
fi
echo "demo: wrote $OUT/compare_ridge/ (overview.png, heatmaps.png, summary.md):"
grep -A3 -i "snr" "$OUT/compare_ridge/summary.md" | head -n 4 | sed 's/^/demo:   /'

# the steep sample: fields on 20-40 degree slopes (valley sides, hillside
# terraces, vineyards on a cone), where projection's smearing shows
T=samples/steep
T_IN="--parcels $T/parcels.gpkg:parcels --veg wheat,barley,vineyard,unused --elevation $T/elevation.gpkg --textures $T/textures.csv"
# shellcheck disable=SC2086
if ! "$TRS" render $T_IN --quiet --shadows --outlines --width 1280 --height 800 --spp 4 \
        -o "$OUT/steep_view.png.tmp.png" --stats 2> "$OUT/steep_view.stats"; then
    cat "$OUT/steep_view.stats" >&2
    rm -f "$OUT/steep_view.png.tmp.png"
    echo "demo: terrascene render failed on $T" >&2
    exit 1
fi
mv "$OUT/steep_view.png.tmp.png" "$OUT/steep_view.png"
echo "demo: wrote $OUT/steep_view.png (the steep sample, default camera)"
# shellcheck disable=SC2086
if ! "$TRS" compare $T_IN --quiet -o "$OUT/compare_steep" > /dev/null; then
    echo "demo: terrascene compare failed on $T" >&2
    exit 1
fi
cp "$OUT/compare_steep/closeup.png" "$OUT/steep_closeup.png"
echo "demo: wrote $OUT/compare_steep/ and $OUT/steep_closeup.png (steepest parcel, projection | flatten):"
grep -m 2 -E "^\*\*Lower|^\| L2 stretch" "$OUT/compare_steep/summary.md" | sed 's/^/demo:   /'
