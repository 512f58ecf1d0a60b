#!/bin/sh
# run_plugin_tests.sh - the QGIS side of `make test` (make test-plugin).
#
#   1. headless plugin tests (pytest, QT_QPA_PLATFORM=offscreen, real QGIS 3.22)
#   2. make the plugin zip and check its layout
#   3. qgis_process.bin run terrascene:render with the UNZIPPED plugin enabled
#      in a fresh profile (pytest tests/plugin/test_qgis_process.py)
#   4. real QGIS desktop under Xvfb, fresh profile, the plugin installed from
#      the zip by the plugin installer (Install from ZIP):
#      the toolbar button is clicked, the dialog must fit 700 px, the dock must
#      show an image, orbit, identify, side by side, the distortion view (heat
#      map, legend, figures; screenshots checked by pixels); judged by
#      result.json under a timeout, never by QGIS's exit status; no
#      QObject::moveToThread warning in QGIS's log.
#
# Without python3-qgis every step is skipped with the reason (exit 0); without
# Xvfb only step 4 is.  Artifacts (screenshots, logs) go to
# tests/scratch/plugin/ (git-ignored).  E2E_TIMEOUT (s, default 240) bounds
# the desktop run.
set -u
cd "$(dirname "$0")/../.."
ROOT=$(pwd)
PY=${PYTHON:-/usr/bin/python3}
ART=${TERRASCENE_ARTIFACTS:-$ROOT/tests/scratch/plugin}
E2E_TIMEOUT=${E2E_TIMEOUT:-240}
export QT_QPA_PLATFORM=offscreen
export XDG_RUNTIME_DIR=${XDG_RUNTIME_DIR:-/tmp/runtime-$(id -u)}
mkdir -p "$XDG_RUNTIME_DIR" && chmod 700 "$XDG_RUNTIME_DIR" 2>/dev/null || true
fail=0
say() { echo "run_plugin_tests: $*"; }

if ! "$PY" -c "import qgis.core" >/dev/null 2>&1; then
    say "SKIPPED: QGIS Python bindings are not installed (apt-get install qgis python3-qgis)"
    exit 0
fi
if ! [ -e build/libterrascene.so.0 ]; then
    say "FAILED: build/libterrascene.so.0 is missing (run make)"; exit 1
fi
rm -rf "$ART"
mkdir -p "$ART"

# The tests load a private snapshot of the library (a rebuild elsewhere in
# the tree cannot pull it away mid-run).
SNAP="$ART/lib"
mkdir -p "$SNAP"
cp -L build/libterrascene.so.0 "$SNAP/libterrascene.so.0"
cp -L build/libterrascene_image.so.0 "$SNAP/libterrascene_image.so.0"

# -- 1. headless ---------------------------------------------------------------
say "1/4 headless plugin tests"
TERRASCENE_LIBRARY="$SNAP/libterrascene.so.0" \
    timeout 900 "$PY" -m pytest -q -p no:cacheprovider tests/plugin/test_plugin_headless.py \
    tests/plugin/test_plugin_defects.py tests/plugin/test_plugin_distortion.py \
    tests/plugin/test_plugin_stages.py tests/plugin/test_plugin_animation.py \
    tests/plugin/test_export_dock.py tests/plugin/test_export_alg.py \
    tests/plugin/test_compare_alg.py tests/plugin/test_plugin_scene_file.py \
    tests/plugin/test_plugin_realland.py \
    || { say "FAILED: headless plugin tests"; fail=1; }

# -- 2. zip ------------------------------------------------------------------------
say "2/4 plugin zip"
ZIP="$ART/terrascene_qgis.zip"
TERRASCENE_ZIP_LIB="$SNAP/libterrascene.so.0" TERRASCENE_ZIP_OUT="$ZIP" \
    sh tests/tools/plugin_zip.sh >"$ART/zip.log" 2>&1 || { say "FAILED: plugin_zip.sh (see $ART/zip.log)"; fail=1; }
UNZ="$ART/unzipped"
if [ -e "$ZIP" ] && ! "$PY" - "$ZIP" "$UNZ" <<'EOF'
import os, sys, zipfile
z = zipfile.ZipFile(sys.argv[1])
names = z.namelist()
tops = {n.split("/")[0] for n in names}
assert tops == {"terrascene_qgis"}, tops
for need in ("terrascene_qgis/metadata.txt", "terrascene_qgis/__init__.py",
             "terrascene_qgis/icon.png", "terrascene_qgis/ext/terrascene/_lib.py",
             "terrascene_qgis/ext/terrascene/libterrascene.so.0",
             "terrascene_qgis/ext/terrascene/libterrascene_image.so.0"):
    assert need in names, need
info = z.getinfo("terrascene_qgis/ext/terrascene/libterrascene.so.0")
assert (info.external_attr >> 28) != 0xA, "the library is a symlink"
assert info.file_size > 100000, info.file_size
assert not any("__pycache__" in n for n in names)
meta = z.read("terrascene_qgis/metadata.txt").decode()
assert "hasProcessingProvider=yes" in meta and "qgisMinimumVersion=3.22" in meta
assert "Linux x86_64" in meta
z.extractall(sys.argv[2])
print("zip layout ok: %d files" % len(names))
EOF
then
    say "FAILED: zip layout"; fail=1
fi

# -- 3. qgis_process --------------------------------------------------------------
say "3/4 qgis_process.bin run terrascene:render (plugin from the zip, fresh profile)"
if [ -d "$UNZ/terrascene_qgis" ]; then
    env -u TERRASCENE_LIBRARY TERRASCENE_PLUGIN_DIR="$UNZ" \
        timeout 600 "$PY" -m pytest -q -p no:cacheprovider tests/plugin/test_qgis_process.py \
        || { say "FAILED: qgis_process tests"; fail=1; }
else
    say "FAILED: no unzipped plugin for qgis_process"; fail=1
fi

# -- 4. desktop under Xvfb ------------------------------------------------------------
say "4/4 QGIS desktop under Xvfb (button click, dock image, screenshots)"
if ! command -v Xvfb >/dev/null 2>&1 || ! command -v qgis >/dev/null 2>&1; then
    say "SKIPPED desktop e2e: Xvfb (package xvfb) or qgis is not installed"
elif ! [ -d "$UNZ/terrascene_qgis" ]; then
    say "FAILED: no plugin zip to install"; fail=1
else
    E2E="$ART/e2e"
    PROF="$E2E/profiles"
    # a fresh profile without the plugin: e2e_code.py installs it from the
    # zip through the plugin installer (Install from ZIP)
    mkdir -p "$PROF" "$E2E/data"
    cp -r samples/hilla/. "$E2E/data/"
    rm -f "$E2E/result.json"
    # our own Xvfb on the first free display (xvfb-run needs xauth, which
    # --no-install-recommends leaves out)
    N=90
    while [ -e "/tmp/.X$N-lock" ] || [ -e "/tmp/.X11-unix/X$N" ]; do N=$((N + 1)); done
    Xvfb ":$N" -screen 0 1600x1000x24 -nolisten tcp >"$E2E/xvfb.log" 2>&1 &
    XPID=$!
    i=0
    while ! [ -e "/tmp/.X11-unix/X$N" ] && [ $i -lt 100 ]; do sleep 0.1; i=$((i + 1)); done
    ( unset TERRASCENE_LIBRARY QGIS_PLUGINPATH QT_QPA_PLATFORM
      export DISPLAY=":$N" TERRASCENE_E2E_OUT="$E2E" TERRASCENE_E2E_DATA="$E2E/data"
      export TERRASCENE_E2E_ZIP="$ZIP"
      timeout -k 10 "$E2E_TIMEOUT" qgis --nologo --noversioncheck --profiles-path "$PROF" \
          --code "$ROOT/tests/plugin/e2e_code.py" >"$E2E/qgis.log" 2>&1 ) || true
    kill "$XPID" 2>/dev/null; wait "$XPID" 2>/dev/null
    if [ -e "$E2E/result.json" ] && "$PY" - "$E2E/result.json" <<'EOF'
import json, sys
r = json.load(open(sys.argv[1]))
for s in r["steps"]:
    print("  e2e:", json.dumps(s, default=str)[:200])
if not r.get("ok"):
    print(r.get("error", "no error text"))
sys.exit(0 if r.get("ok") else 1)
EOF
    then
        say "desktop e2e ok; screenshots in $E2E"
        # issue 16: QGIS logged 8x "QObject::moveToThread: Current thread ... is
        # not the object's thread" for the plugin's tasks
        if grep -q "moveToThread" "$E2E/qgis.log"; then
            say "FAILED: QObject::moveToThread warnings in $E2E/qgis.log:"
            grep "moveToThread" "$E2E/qgis.log" | head -3
            fail=1
        fi
    else
        say "FAILED: desktop e2e (see $E2E/result.json, $E2E/progress.json, $E2E/qgis.log)"
        fail=1
    fi
fi
[ $fail -eq 0 ] && say "all plugin checks passed" || say "some plugin checks FAILED"
exit $fail
