"""The CLI's option table (core/cli/cli_opt.c) against each command's --help.

- the option lists of --help are printed from the table's rows (render and
  build: prose), so:
- every option a command's --help names is accepted by that command (the
  parser does not call it unknown), and every row of the command's option
  table (read from its source, core/cli/cmd_<name>.c, plus the common input
  rows of cli_opt.c where the command takes them) is named in its --help;
- every numeric option given a value outside its range, or a non-number,
  exits 2 with a message naming the option, the value and the range as an
  interval "[lo, hi]" (or the allowed values); a missing value names the
  option and what it takes; an unknown option exits 2, with the nearest
  option for a typo;
- `render --threads N` reaches the renderer for parcel + elevation input
  (issue 11 item 6: --stats printed "threads": 2 for --threads 1).

TERRASCENE_BIN picks the binary (default build/terrascene).
"""
import json
import os
import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(os.environ.get("TERRASCENE_BIN", ROOT / "build" / "terrascene"))
HILLA = ROOT / "samples" / "hilla"
INPUTS = ["--parcels", HILLA / "parcels.gpkg", "--elevation", HILLA / "elevation.gpkg",
          "--textures", HILLA / "textures.csv"]
COMMANDS = ["info", "select", "tin", "flatten", "geodesic", "build", "render", "compare", "export"]
HELP_OPT = re.compile(r"(?<![\w\-/])(--[a-z][a-z0-9\-]*|-[a-z])\b")
ROW = re.compile(r'CLI_(?:STR|FLAG)\(\s*"(--[a-z0-9-]+)",\s*(?:"(-[a-z])"|NULL)'
                 r'|CLI_(?:INT|SIZE|NUM|VEC|ENUM|CUSTOM)\(\s*"(--[a-z0-9-]+)"'
                 r'|\.name\s*=\s*"(--[a-z0-9-]+)"')


def run(*args, cwd=None):
    return subprocess.run([str(BIN), *map(str, args)], capture_output=True, text=True, timeout=300,
                          cwd=cwd)


def help_options(cmd):
    r = run(cmd, "--help")
    assert r.returncode == 0, r.stderr
    # "terrascene render --scene" in build's help is render's option, not build's
    others = "|".join(c for c in COMMANDS if c != cmd)
    text = re.sub(r"\b(?:%s)\s+--[a-z0-9-]+" % others, "", r.stdout)
    return set(HELP_OPT.findall(text)) - {"-h", "--help"}


def table_options(cmd):
    """The rows of cmd's option table, read from its source."""
    src = (ROOT / "core" / "cli" / ("cmd_%s.c" % cmd)).read_text()
    names = set()
    for m in ROW.finditer(src):
        names.update(g for g in m.groups() if g)
    call = re.search(r"cli_opt_parse\([^,]+,\s*opts,\s*([^,]+),", src)
    assert call, "cmd_%s.c does not parse through cli_opt_parse" % cmd
    if call.group(1).strip() != "NULL":
        common = (ROOT / "core" / "cli" / "cli_opt.c").read_text()
        body = common[common.index("static size_t input_rows"):common.index("#define INPUT_ROWS_MAX")]
        for m in ROW.finditer(body):
            names.update(g for g in m.groups() if g)
    return names


@pytest.mark.parametrize("cmd", COMMANDS)
def test_help_and_table_agree(cmd):
    helped, table = help_options(cmd), table_options(cmd)
    assert table, cmd
    assert table - helped == set(), "%s: rows not in --help" % cmd
    assert helped - table == set(), "%s: --help names options that are not rows" % cmd


@pytest.mark.parametrize("cmd", COMMANDS)
def test_every_help_option_is_accepted(cmd, tmp_path):
    for opt in sorted(help_options(cmd)):
        r = run(cmd, opt, cwd=tmp_path)
        assert "unknown option" not in r.stderr, (cmd, opt, r.stderr)
        assert "Traceback" not in r.stderr


# (command, option, bad value, interval or choices the message must show)
RANGES = [
    ("render", "--width", "40000", "[1, 32768]"),
    ("render", "--height", "0", "[1, 32768]"),
    ("render", "--width", "12.5", "[1, 32768]"),
    ("render", "--threads", "-1", "[0, 1024]"),
    ("render", "--threads", "two", "[0, 1024]"),
    ("render", "--spp", "0", "1, 4, 9 or 16"),
    ("render", "--spp", "3", "1, 4, 9 or 16"),
    ("render", "--orbit", "0", "[1, 3600]"),
    ("render", "--band-rows", "17", "[0, 32768]"),
    ("render", "--fps", "1000", "[0.01, 100]"),
    ("render", "--vfov", "180", "(0, 180)"),
    ("render", "--tilt", "-5", "[0, 180)"),
    ("render", "--distance", "0", "> 0"),
    ("render", "--exaggeration", "-1", "> 0"),
    ("render", "--haze", "-0.1", ">= 0"),
    ("render", "--outline-width", "0", "> 0"),
    ("render", "--azimuth", "north", "a number"),
    ("render", "--refine", "1001", "[0, 1000]"),
    ("render", "--dem-tolerance", "0", "[1e-06, 1000000]"),
    ("render", "--sun", "10,100", "[-90, 90]"),
    ("render", "--pos", "1,2", "x,y,z"),
    ("render", "--method", "drape", "flatten or projection"),
    ("render", "--shade", "lit", "texture, unlit, or stretch"),
    ("render", "--filter", "gauss", "box or tent"),
    ("render", "--mix", "all", "dominant or strips"),
    ("render", "--z-scale", "0", "> 0"),
    ("tin", "--snap", "-1", "[0, 1000000]"),
    ("tin", "--max-edge", "1e10", "[0, 1000000000]"),
    ("tin", "--min-angle", "31", "[0, 30]"),
    ("tin", "--dem-tolerance", "2e6", "[1e-06, 1000000]"),
    ("flatten", "--refine", "-1", "[0, 10000]"),
    ("flatten", "--landmarks", "x", "[0, 100000000]"),
    ("flatten", "--azimuth", "inf", "a number"),
    ("export", "--exaggeration", "0", "(0, 1000]"),
    ("export", "--refine", "10001", "[0, 10000]"),
    ("export", "--mappings", "two", "one or both"),
    ("export", "--outside", "yes", "include or omit"),
    ("build", "--refine", "1e9", "[0, 1000]"),
    ("build", "--threads", "1025", "[0, 1024]"),
    ("geodesic", "--threads", "-2", "[0, 1024]"),
    ("geodesic", "--subdivide", "17", "[1, 16]"),
    ("geodesic", "--solver", "exact", "point or planar"),
    ("compare", "--width", "8", "[16, 8192]"),
    ("compare", "--spp", "2", "1, 4, 9 or 16"),
    ("compare", "--reference-refine", "0", "[1, 10000]"),
    ("compare", "--offset", "1", "x,y"),
    ("info", "--threads", "99999", "[0, 1024]"),
    ("select", "--z-scale", "-3", "> 0"),
]


@pytest.mark.parametrize("cmd,opt,value,interval", RANGES)
def test_out_of_range_names_option_value_and_range(cmd, opt, value, interval, tmp_path):
    r = run(cmd, opt, value, cwd=tmp_path)
    assert r.returncode == 2, (r.returncode, r.stderr)
    err = r.stderr
    assert opt in err and value in err and interval in err, err
    assert err.startswith("terrascene %s: " % cmd), err
    assert len(err.splitlines()) == 1, err


@pytest.mark.parametrize("cmd,opt,value,interval", RANGES[::6])
def test_the_equals_form_is_checked_alike(cmd, opt, value, interval, tmp_path):
    r = run(cmd, "%s=%s" % (opt, value), cwd=tmp_path)
    assert r.returncode == 2 and interval in r.stderr, r.stderr


@pytest.mark.parametrize("cmd,opt,what", [
    ("render", "--width", "[1, 32768]"),
    ("render", "--spp", "1, 4, 9 or 16"),
    ("render", "-o", "path"),
    ("flatten", "--method", "flatten or projection"),
    ("tin", "--min-angle", "[0, 30]"),
    ("geodesic", "--source", "integer"),
    ("compare", "--height", "[16, 8192]"),
    ("info", "--parcels", "PATH[:LAYER]"),
])
def test_missing_value_names_option_and_what_it_takes(cmd, opt, what):
    r = run(cmd, opt)
    assert r.returncode == 2
    assert "needs a value" in r.stderr and what in r.stderr, r.stderr


@pytest.mark.parametrize("cmd,typo,near", [
    ("render", "--widht", "--width"),
    ("render", "--shadow", "--shadows"),
    ("tin", "--snapp", "--snap"),
    ("flatten", "--metric", "--metrics"),
    ("export", "--mapping", "--mappings"),
    ("info", "--parcel", "--parcels"),
])
def test_unknown_option_suggests_the_nearest(cmd, typo, near):
    r = run(cmd, typo, "1")
    assert r.returncode == 2
    assert "unknown option '%s'" % typo in r.stderr and "did you mean %s?" % near in r.stderr, r.stderr


def test_unknown_option_far_from_any_has_no_suggestion():
    r = run("render", "--completely-different")
    assert r.returncode == 2 and "unknown option" in r.stderr and "did you mean" not in r.stderr


def test_a_flag_given_a_value_is_refused():
    r = run("render", "--shadows=1")
    assert r.returncode == 2 and "--shadows" in r.stderr and "no value" in r.stderr


def test_last_use_wins_and_both_forms_set_the_value(tmp_path):
    """--width 8 --width=24: a 24 x 16 image (read back from the depth buffer size)."""
    obj = tmp_path / "t.obj"
    obj.write_text("v 0 0 0\nv 10 0 0\nv 0 10 0\nf 1 2 3\n")
    r = run("render", "--mesh", obj, "--depth", tmp_path / "d.f32", "--width", "8", "--width=24",
            "--height=16", "--spp", "1", "--quiet")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "d.f32").stat().st_size == 24 * 16 * 4


def stats_line(stderr):
    lines = [l for l in stderr.splitlines() if l.startswith("{")]
    assert len(lines) == 1, stderr
    return json.loads(lines[0])


@pytest.mark.parametrize("threads", [1, 3])
def test_render_threads_reach_the_renderer_for_parcels_and_elevation(threads, tmp_path):
    """Issue 11 item 6: the scene loader reset the count (--stats said 2 for
    --threads 1 on a 2-core machine); 3 is more than this machine's cores,
    so "all cores" cannot pass for it either."""
    r = run("render", *INPUTS, "-o", tmp_path / "r.png", "--width", "64", "--height", "48",
            "--spp", "1", "--stats", "--threads", threads, "--quiet")
    assert r.returncode == 0, r.stderr
    assert stats_line(r.stderr)["threads"] == threads


def test_unknown_command_suggests_the_nearest():
    r = run("rendr")
    assert r.returncode == 2 and "unknown command 'rendr'" in r.stderr and "did you mean render?" in r.stderr
    r = run("frobnicate")
    assert r.returncode == 2 and "did you mean" not in r.stderr
