"""The bindings' function lookup is re-entrant on one thread: declaring a
function (ctypes restype/argtypes) can run the garbage collector, whose
finalizers (a Scene's trs_scene_destroy) look functions up again on the same
thread.  With a plain Lock that hung the process (seen in a pytest run of
tests/python and tests/cli/test_render_cli.py)."""
import os
import subprocess
import sys

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))


def test_lookup_inside_lookup_does_not_hang():
    code = (
        "import sys; sys.path.insert(0, %r)\n"
        "from terrascene import _lib\n"
        "L = _lib.lib()\n"
        "L._funcs.clear()\n"
        "with L._lock:\n"  # as when a finalizer runs inside _get's locked region
        "    f = L._get('trs_errstr')\n"
        "print(f(0).decode())\n" % os.path.join(ROOT, "bindings", "python"))
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=20,
                       env=dict(os.environ))
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "success"

