#!/usr/bin/python3
"""Run every terrascene CLI command on samples/hilla and samples/steep with a
spread of options, with two binaries, and compare what they wrote.

    /usr/bin/python3 tests/tools/cli_outputs_diff.py BEFORE_BIN AFTER_BIN WORKDIR
    /usr/bin/python3 tests/tools/cli_outputs_diff.py --run BIN DIR     (one side only)
    /usr/bin/python3 tests/tools/cli_outputs_diff.py --compare DIR_A DIR_B

Outputs go to WORKDIR/A and WORKDIR/B (each command runs with that folder as
its working directory, inputs by absolute path, so both sides see the same
argument strings).  Compared: every file byte for byte (PNG, TIFF, OBJ, MTL,
GLB, raw buffers, CSV), except JSON (parsed; timing keys *_ms, *seconds,
mrays_per_s, elapsed removed), GeoPackages (an `ogrinfo -ro -al` dump) and
summary.md (lines with timings dropped); plus every command's exit status and
stdout (JSON normalised the same way).  Prints one line per difference and
exits 1 if there is any.  This is a developer tool for refactorings of the
CLI (the option table), not part of `make test`: it takes about a minute.
"""
import json
import os
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
H = ROOT / "samples" / "hilla"
S = ROOT / "samples" / "steep"
HP, HE, HT = str(H / "parcels.gpkg"), str(H / "elevation.gpkg"), str(H / "textures.csv")
SP, SE, ST = str(S / "parcels.gpkg"), str(S / "elevation.gpkg"), str(S / "textures.csv")
HIN = ["--parcels", HP, "--elevation", HE, "--textures", HT, "--quiet"]
SVEG = ["--veg", "wheat,barley,vineyard,unused"]
SIN = ["--parcels", SP, "--elevation", SE, "--textures", ST, "--quiet"] + SVEG
IMG = ["--width", "320", "--height", "200", "--spp", "1"]

# (name, argv after the binary); outputs relative to the run folder
RUNS = [
    ("info_json", ["info", "--json"] + HIN),
    ("info_text", ["info"] + HIN),
    ("info_steep", ["info", "--json", "--parcels", SP, "--elevation", SE] + SVEG),
    ("select_json", ["select", "--json", "--parcels", HP, "--textures", HT, "--quiet"]),
    ("select_text", ["select", "--parcels", HP, "--textures", HT, "--no-check-images", "-q"]),
    ("tin_gpkg", ["tin", "-o", "tin.gpkg", "--json"] + HIN),
    ("tin_obj", ["tin", "--output", "tin.obj", "--snap", "0.02", "--json"] + HIN),
    ("tin_refine", ["tin", "-o", "tin_ref.obj", "--max-edge", "40", "--min-angle", "20",
                    "--parcels", HP, "--elevation", HE, "-q"]),
    ("tin_strips", ["tin", "-o", "tin_strips.gpkg", "--mix", "strips"] + HIN),
    ("flatten", ["flatten", "-o", "flat.obj", "--metrics", "flat.json", "--json"] + HIN),
    ("flatten_proj", ["flatten", "--method", "projection", "--scale", "metric:10", "-o", "proj.obj",
                      "--metrics", "proj.json"] + HIN),
    ("flatten_opts", ["flatten", "--refine", "5", "--azimuth", "30", "--landmarks", "16",
                      "--scale", "metric", "-o", "flat5.obj", "--json"] + HIN),
    ("flatten_steep", ["flatten", "-o", "steep.obj", "--metrics", "steep.json"] + SIN),
    ("render_png", ["render", "-o", "r.png", "--ids", "r.i64", "--depth", "r.f32", "--tris", "r.i32",
                    "--stats", "--threads", "1"] + IMG + HIN),
    ("render_threads2", ["render", "-o", "r2.png", "--stats", "--threads", "2"] + IMG + HIN),
    ("render_orbit", ["render", "-o", "ro.png", "--azimuth", "120", "--tilt", "40", "--vfov", "50",
                      "--shadows", "--outlines", "--outline-width", "2", "--haze", "0.5",
                      "--sun", "200,30", "--exaggeration", "2", "--filter", "box", "--spp", "4",
                      "--width", "200", "--height", "150"] + HIN),
    ("render_pos", ["render", "-o", "rp.png", "--pos", "10,-400,300", "--look", "0,0,0",
                    "--up", "0,0,1", "--method", "projection", "--shade", "stretch", "--flat",
                    "--transparent"] + IMG + HIN),
    ("render_scale", ["render", "-o", "rs.jpg", "--scale", "metric:20", "--refine", "3",
                      "--mix", "strips", "--preview", "--shade", "unlit"] + IMG + HIN),
    ("render_ortho", ["render", "-o", "ortho.tif", "--ortho", "--width", "160", "--spp", "1"] + HIN),
    ("render_bands", ["render", "-o", "rb.png", "--band-rows", "64", "--ids", "rb.i64"] + IMG + HIN),
    ("render_orbitn", ["render", "-o", "orb.png", "--orbit", "3", "--animation", "orb.gif",
                       "--fps", "5", "--width", "96", "--height", "64", "--spp", "1"] + HIN),
    ("render_views", ["render", "--views", "views.csv", "-o", "v.png", "--ids", "v.i64", "--width", "96",
                      "--height", "64", "--spp", "1"] + HIN),
    ("err_views", ["render", "--views", "bad_views.csv", "-o", "bv.png", "--width", "32", "--height", "32"]
     + HIN),
    ("render_steep", ["render", "-o", "steep.png", "--stats", "--target", "0,0,0",
                      "--distance", "900"] + IMG + SIN),
    ("export_glb", ["export", "-o", "s.glb", "--json"] + HIN),
    ("export_obj", ["export", "-o", "s.obj", "--method", "projection"] + HIN),
    ("export_gltf", ["export", "-o", "s.gltf", "--mappings", "one", "--outside", "omit",
                     "--exaggeration", "1.5", "--scale", "metric:30", "--refine", "10"] + HIN),
    ("build", ["build", "-o", "scene.gpkg", "--json"] + HIN),
    ("render_scene", ["render", "--scene", "scene.gpkg", "-o", "rsc.png", "--ids", "rsc.i64",
                      "--stats"] + IMG),
    ("geodesic", ["geodesic", "--mesh", "tin.obj", "--source", "0"]),
    ("geodesic_opts", ["geodesic", "--mesh", "tin.obj", "--source", "-1", "--subdivide", "1",
                       "--solver", "planar", "--threads", "1"]),
    ("compare_ridge", ["compare", "--synthetic", "ridge", "-o", "cmp", "--width", "64",
                       "--height", "64", "--spp", "1", "--quiet"]),
    # usage errors: only the exit status is compared (the messages improve)
    ("err_width", ["render", "-o", "x.png", "--width", "40000"] + HIN),
    ("err_threads", ["render", "-o", "x.png", "--threads", "-1"] + HIN),
    ("err_spp", ["render", "-o", "x.png", "--spp", "0"] + HIN),
    ("err_missing", ["render", "-o"]),
    ("err_unknown", ["tin", "-o", "x.gpkg", "--snapp", "1"] + HIN),
    ("err_nonnum", ["flatten", "--refine", "abc"] + HIN),
    ("err_zscale", ["info", "--z-scale", "0"] + HIN),
]

TIMING = re.compile(r"(_ms|seconds|mrays_per_s|elapsed)$")
ERR_ONLY_STATUS = re.compile(r"^err_")


def strip_timing(o):
    if isinstance(o, dict):
        return {k: strip_timing(v) for k, v in o.items() if not TIMING.search(k)}
    if isinstance(o, list):
        return [strip_timing(v) for v in o]
    return o


def norm_text(text):
    """JSON lines parsed and stripped of timings; other lines kept."""
    out = []
    for line in text.splitlines():
        s = line.strip()
        if s.startswith("{"):
            try:
                out.append(json.dumps(strip_timing(json.loads(s)), sort_keys=True))
                continue
            except ValueError:
                pass
        out.append(line)
    return out


def run_all(binary, folder):
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "views.csv").write_text("\ufeffname,azimuth,tilt,distance,vfov,zoom,target,pos,look,up,ortho\n"
                                      "a,30,40,,,,,,,,\n\n"
                                      "b,,,900,50,1.5,\"0,0,0\",,,,\n"
                                      "c,,,,,,,\"100,-500,400\",\"0,0,0\",\"0,0,1\",0\n"
                                      "top,,,,,,,,,,1\n")
    (folder / "bad_views.csv").write_text("name,tilt\na,200\n")
    env = dict(os.environ)
    log = {}
    for name, argv in RUNS:
        p = subprocess.run([str(Path(binary).resolve())] + argv, cwd=folder, capture_output=True, text=True,
                           env=env, timeout=600)
        log[name] = {"rc": p.returncode, "stdout": p.stdout, "stderr": p.stderr,
                     "stats": [l for l in p.stderr.splitlines() if l.startswith("{")]}
        print("%-16s rc %d" % (name, p.returncode), file=sys.stderr)
    (folder / "_runs.json").write_text(json.dumps(log, indent=1))


def gpkg_dump(path):
    p = subprocess.run(["ogrinfo", "-ro", "-al", str(path)], capture_output=True, text=True)
    lines = [l for l in p.stdout.splitlines() if not l.startswith("INFO: Open of")]
    return lines


def compare(a, b):
    a, b = Path(a), Path(b)
    diffs = []
    ra = json.loads((a / "_runs.json").read_text())
    rb = json.loads((b / "_runs.json").read_text())
    for name in ra:
        x, y = ra[name], rb.get(name)
        if y is None:
            diffs.append("%s: missing in B" % name)
            continue
        if x["rc"] != y["rc"]:
            diffs.append("%s: exit status %d vs %d" % (name, x["rc"], y["rc"]))
        if ERR_ONLY_STATUS.match(name):
            continue
        if norm_text(x["stdout"]) != norm_text(y["stdout"]):
            diffs.append("%s: stdout differs" % name)
        if norm_text("\n".join(x["stats"])) != norm_text("\n".join(y["stats"])):
            diffs.append("%s: --stats differ: %s vs %s" % (name, norm_text("\n".join(x["stats"])),
                                                           norm_text("\n".join(y["stats"]))))
    fa = sorted(p.relative_to(a) for p in a.rglob("*") if p.is_file() and p.name != "_runs.json")
    fb = sorted(p.relative_to(b) for p in b.rglob("*") if p.is_file() and p.name != "_runs.json")
    if fa != fb:
        diffs.append("file sets differ: only A %s, only B %s"
                     % (sorted(set(map(str, fa)) - set(map(str, fb))),
                        sorted(set(map(str, fb)) - set(map(str, fa)))))
    ncmp = 0
    for rel in fa:
        pa, pb = a / rel, b / rel
        if not pb.exists():
            continue
        ncmp += 1
        suf = pa.suffix.lower()
        if suf == ".json":
            ja, jb = strip_timing(json.loads(pa.read_text())), strip_timing(json.loads(pb.read_text()))
            if ja != jb:
                diffs.append("%s: JSON differs (timing keys removed)" % rel)
        elif suf == ".gpkg":
            if gpkg_dump(pa) != gpkg_dump(pb):
                diffs.append("%s: ogrinfo -al dumps differ" % rel)
        elif suf == ".md":
            la = [l for l in pa.read_text().splitlines() if not re.search(r"\d+(\.\d+)? ?(s|ms)\b", l)]
            lb = [l for l in pb.read_text().splitlines() if not re.search(r"\d+(\.\d+)? ?(s|ms)\b", l)]
            if la != lb:
                diffs.append("%s: differs (timing lines dropped)" % rel)
        elif pa.read_bytes() != pb.read_bytes():
            diffs.append("%s: bytes differ" % rel)
    for d in diffs:
        print("DIFF " + d)
    print("%d runs, %d files compared, %d differences" % (len(ra), ncmp, len(diffs)))
    return 1 if diffs else 0


def main(argv):
    if len(argv) == 3 and argv[0] == "--run":
        run_all(argv[1], argv[2])
        return 0
    if len(argv) == 3 and argv[0] == "--compare":
        return compare(argv[1], argv[2])
    if len(argv) == 3:
        w = Path(argv[2])
        run_all(argv[0], w / "A")
        run_all(argv[1], w / "B")
        return compare(w / "A", w / "B")
    print(__doc__, file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
