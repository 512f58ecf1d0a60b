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


def test_partial_alpha_is_read_straight(tmp_path):
    """A PNG's colours under a partial alpha come back as stored (straight
    alpha, as trs_image_write writes and the ground compositing takes them);
    OpenImageIO premultiplied them by alpha (78 with alpha 34 read as 10)."""
    import numpy as np
    from PIL import Image
    sys.path.insert(0, os.path.join(ROOT, "bindings", "python"))
    import terrascene as ts
    rng = np.random.default_rng(12)
    rgba = rng.integers(0, 256, size=(29, 31, 4), dtype=np.uint8)
    rgba[0, 0] = (78, 204, 64, 34)
    Image.fromarray(rgba, "RGBA").save(tmp_path / "a.png")
    got = ts.read_image(tmp_path / "a.png")
    assert tuple(got[0, 0]) == (78, 204, 64, 34)
    assert (got == rgba).all(), int(np.abs(got.astype(int) - rgba).max())
    # and the library's own writer round-trips it
    ts.write_image(tmp_path / "b.png", rgba)
    assert (np.asarray(Image.open(tmp_path / "b.png").convert("RGBA")) == rgba).all()
    assert (ts.read_image(tmp_path / "b.png") == rgba).all()
