#!/bin/sh
# plugin_zip.sh - build build/terrascene_qgis.zip for QGIS "Install from ZIP".
#
# Layout inside the zip:
#   terrascene_qgis/                 the plugin (metadata.txt at its top)
#   terrascene_qgis/ext/terrascene/  the Python bindings, with
#   terrascene_qgis/ext/terrascene/libterrascene.so.0   (a real file; the
#                                    bindings look next to the package first)
#   terrascene_qgis/ext/terrascene/libterrascene_image.so.0  the image module
#                                    (OpenImageIO), loaded by the library from
#                                    beside itself on the first image use
#   terrascene_qgis/ext/terrascene/web/  the exported web page's viewer files
#                                    (build/web, when make web-deps made them)
# The library is the Linux x86_64 build of this tree against Debian's GDAL,
# PROJ and OpenImageIO.  Called by `make plugin-zip` (after `make`).
# TERRASCENE_ZIP_LIB / TERRASCENE_ZIP_OUT override the library and the zip path
# (the image module is taken from beside TERRASCENE_ZIP_LIB).
set -eu
cd "$(dirname "$0")/../.."
LIB=${TERRASCENE_ZIP_LIB:-build/libterrascene.so.0}
ZIP=${TERRASCENE_ZIP_OUT:-build/terrascene_qgis.zip}
PY=${PYTHON:-/usr/bin/python3}
MOD=$(dirname "$LIB")/libterrascene_image.so.0
[ -e "$LIB" ] || { echo "plugin_zip: $LIB is missing; run make first" >&2; exit 1; }
[ -e "$MOD" ] || { echo "plugin_zip: $MOD (the image module) is missing; run make first" >&2; exit 1; }
STAGE=$(mktemp -d "${TMPDIR:-/tmp}/terrascene-zip.XXXXXX")
trap 'rm -rf "$STAGE"' EXIT
mkdir -p "$STAGE/terrascene_qgis/ext" "$(dirname "$ZIP")"
# plugin sources (no caches)
(cd plugin && tar --exclude='__pycache__' --exclude='*.pyc' --exclude='ext' -cf - terrascene_qgis) |
    (cd "$STAGE" && tar -xf -)
(cd bindings/python && tar --exclude='__pycache__' --exclude='*.pyc' -cf - terrascene) |
    (cd "$STAGE/terrascene_qgis/ext" && tar -xf -)
# the library as a real file (cp -L follows the soname symlink)
cp -L "$LIB" "$STAGE/terrascene_qgis/ext/terrascene/libterrascene.so.0"
strip --strip-debug "$STAGE/terrascene_qgis/ext/terrascene/libterrascene.so.0" 2>/dev/null || true
cp -L "$MOD" "$STAGE/terrascene_qgis/ext/terrascene/libterrascene_image.so.0"
strip --strip-debug "$STAGE/terrascene_qgis/ext/terrascene/libterrascene_image.so.0" 2>/dev/null || true
cp LICENSE "$STAGE/terrascene_qgis/LICENSE" 2>/dev/null || true
# the web page's viewer files (make web-deps), found by Scene.export beside the library
if [ -f build/web/three.min.js ]; then cp -r build/web "$STAGE/terrascene_qgis/ext/terrascene/web"; fi
rm -f "$ZIP"
"$PY" - "$STAGE" "$ZIP" <<'PYEOF'
import os, sys, zipfile
stage, out = sys.argv[1], sys.argv[2]
with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
    for root, dirs, files in os.walk(os.path.join(stage, "terrascene_qgis")):
        dirs.sort()
        for f in sorted(files):
            p = os.path.join(root, f)
            arc = os.path.relpath(p, stage)
            info = zipfile.ZipInfo.from_file(p, arc)
            with open(p, "rb") as fh:
                z.writestr(info, fh.read(), zipfile.ZIP_DEFLATED)
PYEOF
echo "plugin_zip: wrote $ZIP ($(du -k "$ZIP" | cut -f1) KiB)"
