"""make install DESTDIR=... PREFIX=/usr/local gives a header, a library with
its soname links, its image module and a pkg-config file that a C program
builds against; the installed CLI writes a PNG through the installed module."""
import os
import subprocess
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def test_install_layout_and_pkg_config_build():
    with tempfile.TemporaryDirectory() as d:
        dest = os.path.join(d, "root")
        subprocess.run(["make", "-s", "install", "DESTDIR=" + dest, "PREFIX=/usr/local"],
                       cwd=ROOT, check=True, stdout=subprocess.DEVNULL)
        pre = os.path.join(dest, "usr/local")
        assert os.path.isfile(os.path.join(pre, "include/terrascene.h"))
        lib = os.path.join(pre, "lib")
        assert os.path.islink(os.path.join(lib, "libterrascene.so"))
        assert os.readlink(os.path.join(lib, "libterrascene.so")) == "libterrascene.so.0"
        assert os.path.islink(os.path.join(lib, "libterrascene.so.0"))
        assert os.path.isfile(os.path.realpath(os.path.join(lib, "libterrascene.so.0")))
        soname = subprocess.run(["objdump", "-p", os.path.join(lib, "libterrascene.so")],
                                capture_output=True, text=True, check=True).stdout
        assert "SONAME               libterrascene.so.0" in soname
        # only trs_ symbols are exported
        syms = subprocess.run(["nm", "-D", "--defined-only", os.path.join(lib, "libterrascene.so")],
                              capture_output=True, text=True, check=True).stdout.split("\n")
        names = [l.split()[-1] for l in syms if l.strip()]
        assert names and all(n.startswith("trs_") for n in names), [n for n in names if not n.startswith("trs_")][:5]
        env = dict(os.environ, PKG_CONFIG_PATH=os.path.join(lib, "pkgconfig"),
                   PKG_CONFIG_SYSROOT_DIR=dest)
        flags = subprocess.run(["pkg-config", "--cflags", "--libs", "terrascene"], env=env,
                               capture_output=True, text=True, check=True).stdout.split()
        src = os.path.join(d, "p.c")
        with open(src, "w") as f:
            f.write('#include <terrascene.h>\n#include <stdio.h>\n#include <string.h>\n'
                    'int main(void){ puts(trs_errstr(0)); return strcmp(trs_errstr(0), "success"); }\n')
        exe = os.path.join(d, "p")
        subprocess.run(["cc", "-std=c11", "-Wall", "-Werror", src, "-o", exe] + flags, check=True)
        out = subprocess.run([exe], env=dict(os.environ, LD_LIBRARY_PATH=lib),
                             capture_output=True, text=True, check=True).stdout
        assert out.strip() == "success"
        # the image module beside the library (found there by the library: the
        # DESTDIR tree is not PREFIX, so only "beside" can find it)
        mod = os.path.join(lib, "libterrascene_image.so.0")
        assert os.path.isfile(mod) and not os.path.islink(mod)
        obj = os.path.join(d, "m.obj")
        with open(obj, "w") as f:
            f.write("v 0 0 0\nv 10 0 0\nv 10 10 1\nf 1 2 3\n")
        # a TIFF output goes through OpenImageIO (a PNG is written by the
        # library's own zlib writer and loads no module)
        img = os.path.join(d, "m.tif")
        env = dict(os.environ, LD_DEBUG="files")
        r = subprocess.run([os.path.join(pre, "bin", "terrascene"), "render", "--mesh", obj, "--width", "16",
                            "--height", "8", "-o", img], env=env, capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, r.stderr[-2000:]
        files = {l.split("file=")[1].split()[0] for l in r.stderr.splitlines() if "file=" in l}
        files = {os.path.realpath(f) for f in files if "libterrascene_image" in f}
        assert files == {os.path.realpath(mod)}, files
        with open(img, "rb") as f:
            assert f.read(4) in (b"II*\x00", b"MM\x00*")
