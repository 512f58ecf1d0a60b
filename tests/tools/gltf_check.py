"""The Khronos glTF Validator (npm gltf-validator, installed by `make web-deps`)
run on one .glb / .gltf for the CLI tests: skips where node is missing,
fails where the package is missing or the file has an error or a warning.
GPL-2.0-or-later.
"""
import json
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
VALIDATOR = ROOT / "tests" / "tools" / "gltf_validate.mjs"
NODE_MODULES = ROOT / "core" / "web" / "node_modules"


def validate(path):
    """The validator's report of @p path (asserted free of errors and warnings)."""
    if shutil.which("node") is None:
        pytest.skip("node is not installed: the Khronos glTF Validator (npm gltf-validator) cannot run")
    assert (NODE_MODULES / "gltf-validator").is_dir(), \
        "npm gltf-validator is not installed: run `make web-deps` (npm ci in core/web)"
    r = subprocess.run(["node", str(VALIDATOR), str(path)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    rep = json.loads(r.stdout)
    bad = [m for m in rep["messages"] if m["severity"] <= 1]
    assert rep["numErrors"] == 0 and rep["numWarnings"] == 0, bad[:10]
    return rep
