"""Bindings tests: import terrascene from bindings/python (the source tree).

Unless TERRASCENE_LIBRARY is set, the tests load a private snapshot of
build/libterrascene.so.0: a rebuild of the shared tree during the run then
cannot pull the library from under the test process.
"""
import atexit
import os
import shutil
import sys
import tempfile

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
sys.path.insert(0, os.path.join(ROOT, "bindings", "python"))

_built = os.path.join(ROOT, "build", "libterrascene.so.0")
if not os.environ.get("TERRASCENE_LIBRARY") and os.path.exists(_built):
    _d = tempfile.mkdtemp(prefix="terrascene-lib-")
    shutil.copy(os.path.realpath(_built), os.path.join(_d, "libterrascene.so.0"))
    # the image module (OpenImageIO), which the library loads from beside itself
    _mod = os.path.join(ROOT, "build", "libterrascene_image.so.0")
    if os.path.exists(_mod):
        shutil.copy(_mod, os.path.join(_d, "libterrascene_image.so.0"))
    os.environ["TERRASCENE_LIBRARY"] = os.path.join(_d, "libterrascene.so.0")
    atexit.register(shutil.rmtree, _d, True)
