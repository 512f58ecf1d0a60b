"""The image module (libterrascene_image.so.0) is loaded once, on the first
image call, also when that first call comes from several threads at once
(the plugin reads textures in worker threads): every thread gets the right
pixels, and the process maps one module.  The PNG is written by Pillow, an
independent writer."""
import os
import subprocess
import sys

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))

CODE = r"""
import sys, threading
sys.path.insert(0, sys.argv[1])
import numpy as np
import terrascene as ts
maps = lambda: [l.split()[-1] for l in open('/proc/self/maps') if 'libterrascene_image' in l]
assert not maps(), 'the module is mapped before any image call'
want = np.load(sys.argv[3])
n = 8
barrier = threading.Barrier(n)
errors = []
def work():
    try:
        barrier.wait()
        got = ts.read_image(sys.argv[2])
        if got.shape != want.shape or not (got == want).all():
            errors.append('wrong pixels %r' % (got.shape,))
    except Exception as e:  # noqa: BLE001
        errors.append(repr(e))
ths = [threading.Thread(target=work) for _ in range(n)]
for t in ths: t.start()
for t in ths: t.join()
assert not errors, errors
print(len(set(maps())))
"""


def test_first_image_use_from_eight_threads(tmp_path):
    import numpy as np
    from PIL import Image
    rng = np.random.default_rng(11)
    rgba = rng.integers(0, 256, size=(37, 53, 4), dtype=np.uint8)
    rgba[..., 3] = 255  # opaque: straight vs associated alpha is not this test's subject
    Image.fromarray(rgba, "RGBA").save(tmp_path / "t.png")
    np.save(tmp_path / "want.npy", rgba)
    r = subprocess.run([sys.executable, "-c", CODE, os.path.join(ROOT, "bindings", "python"),
                        str(tmp_path / "t.png"), str(tmp_path / "want.npy")],
                       capture_output=True, text=True, timeout=120, env=dict(os.environ))
    assert r.returncode == 0, r.stderr[-3000:]
    assert r.stdout.strip() == "1"
