"""Flattening corpus (issue 13): default `flatten` is never more distorted
than top-down projection, per parcel, on generated land of the kinds where
it used to lose (near-flat districts over a coarse DEM-like TIN with
Steiner vertices and slivers along the parcel boundaries; many small
gentle parcels, some outside the elevation hull; steep fields), and its
refinement reports convergence per parcel surface.

The scenes go through the real CLI inputs: GeoPackages written with OGR by
tests/cli/flatten_corpus.py (fixed seeds).  The check is the issue's:
`flatten --metrics F.json` against `flatten --method projection --metrics
P.json`, parcels matched by fid: l2_stretch and linf_stretch each no more
than projection's + 1e-6, flipped == 0.  Prints win/loss/tie counts.

Run: /usr/bin/python3 -m pytest -q -s tests/cli/test_flatten_corpus.py
GPL-2.0-or-later.
"""
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(os.environ.get("TERRASCENE_BIN", ROOT / "build" / "terrascene"))
sys.path.insert(0, str(Path(__file__).resolve().parent))
import flatten_corpus  # noqa: E402

pytestmark = pytest.mark.skipif(not BIN.exists(), reason="build/terrascene missing")

TOL = 1e-6


def run(*args):
    r = subprocess.run([str(BIN), *map(str, args)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    return r


@pytest.fixture(scope="module", params=sorted(flatten_corpus.KINDS))
def scene(request, tmp_path_factory):
    d = tmp_path_factory.mktemp(request.param)
    pp, ep = flatten_corpus.make(request.param, str(d))
    inputs = ["--parcels", pp, "--elevation", ep, "-q"]
    run("flatten", *inputs, "--metrics", d / "F.json", "-o", d / "F.obj")
    run("flatten", "--method", "projection", *inputs, "--metrics", d / "P.json", "-o", d / "P.obj")
    with open(d / "F.json") as fh:
        f = json.load(fh)
    with open(d / "P.json") as fh:
        p = json.load(fh)
    return request.param, inputs, d, f, p


def test_never_worse_than_projection_per_parcel(scene):
    kind, _, _, f, p = scene
    proj = {q["fid"]: q for q in p["parcels"]}
    assert len(proj) == len(f["parcels"]) > 0
    win = loss = tie = 0
    bad = []
    for q in f["parcels"]:
        r = proj[q["fid"]]
        assert q["triangles"] == r["triangles"]
        ok = (q["l2_stretch"] <= r["l2_stretch"] + TOL and q["linf_stretch"] <= r["linf_stretch"] + TOL
              and q["flipped"] == 0)
        if not ok:
            loss += 1
            bad.append((q["fid"], q["l2_stretch"], r["l2_stretch"], q["linf_stretch"], r["linf_stretch"],
                        q["flipped"]))
        elif q["l2_stretch"] < r["l2_stretch"] - 1e-9 or q["linf_stretch"] < r["linf_stretch"] - TOL:
            win += 1
        else:
            tie += 1
    print("\n  corpus %s: %d parcels, flatten vs projection win/loss/tie %d/%d/%d; total L2 %.9f vs %.9f, "
          "Linf %.6f vs %.6f" % (kind, len(f["parcels"]), win, loss, tie, f["total"]["l2_stretch"],
                                 p["total"]["l2_stretch"], f["total"]["linf_stretch"],
                                 p["total"]["linf_stretch"]))
    assert not bad, "flatten worse than projection (fid, L2, L2 proj, Linf, Linf proj, flipped): %s" % bad[:10]
    assert f["total"]["flipped"] == 0 and f["total"]["mirrored"] == 0


def test_refinement_converges_and_is_reported_per_part(scene):
    kind, _, _, f, _ = scene
    n = conv = 0
    for q in f["parcels"]:
        assert len(q["parts"]) == q["surfaces"] >= 1
        assert sum(t["triangles"] for t in q["parts"]) == q["triangles"]
        for t in q["parts"]:
            n += 1
            conv += t["converged"]
            assert 0 <= t["iterations"] <= f["refine"]
            assert 0 <= t["energy"] <= t["energy_start"]
            assert t["start"] in ("mds", "projection")
            assert t["guard"] in ("none", "blend", "projection")
    print("\n  corpus %s: %d of %d parts converged, at most %d iterations" %
          (kind, conv, n, f["refinement"]["iterations_max"]))
    assert f["refinement"]["parts"] == n and f["refinement"]["converged"] == conv
    assert conv == n, "every part converges within the default cap of %d" % f["refine"]


def test_refine_cap_stops_before_convergence(scene):
    kind, inputs, d, f, p = scene
    run("flatten", *inputs, "--refine", "2", "--metrics", d / "F2.json")
    with open(d / "F2.json") as fh:
        g = json.load(fh)
    proj = {q["fid"]: q for q in p["parcels"]}
    its = [t["iterations"] for q in g["parcels"] for t in q["parts"]]
    assert max(its) <= 2
    assert any(not t["converged"] for q in g["parcels"] for t in q["parts"])
    # rule 1 holds under any cap (the projection guard)
    for q in g["parcels"]:
        r = proj[q["fid"]]
        assert q["l2_stretch"] <= r["l2_stretch"] + TOL and q["linf_stretch"] <= r["linf_stretch"] + TOL
        assert q["flipped"] == 0


def _obj_groups(path):
    """v, vt and per group its faces as (v, vt) index triples (0-based)."""
    v, vt, groups, cur = [], [], {}, None
    with open(path) as fh:
        for line in fh:
            w = line.split()
            if not w:
                continue
            if w[0] == "v":
                v.append([float(x) for x in w[1:4]])
            elif w[0] == "vt":
                vt.append([float(x) for x in w[1:3]])
            elif w[0] == "g":
                cur = groups.setdefault(w[1], [])
            elif w[0] == "f":
                cur.append([tuple(int(i) - 1 for i in c.split("/")) for c in w[1:4]])
    return np.array(v), np.array(vt), groups


def _stretch(V, T, faces):
    """Sander L2 / Linf of one surface, computed here from the OBJ (UV area
    scaled to surface area; singular values of d(surface)/d(uv)), and the
    count of UV triangles wound against the surface seen from above."""
    f = np.array(faces)
    P, Q = V[f[:, :, 0]], T[f[:, :, 1]]
    P = P - P.mean(axis=(0, 1))
    e3 = np.stack([P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]], axis=2)
    e2 = np.stack([Q[:, 1] - Q[:, 0], Q[:, 2] - Q[:, 0]], axis=2)
    a3 = 0.5 * np.linalg.norm(np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]), axis=1)
    auv = 0.5 * np.linalg.det(e2)
    axy = 0.5 * np.linalg.det(e3[:, :2, :])
    k = np.sqrt(np.abs(auv).sum() / a3.sum())
    sv = np.linalg.svd(e3 @ np.linalg.inv(e2), compute_uv=False) * k
    keep = a3 > 0
    l2 = np.sqrt((a3[keep] * 0.5 * (sv[keep] ** 2).sum(axis=1)).sum() / a3[keep].sum())
    return l2, sv[keep, 0].max(), int((np.sign(auv) != np.sign(axy)).sum())


def test_never_worse_than_projection_per_part_from_the_obj(scene):
    """Rule 1 per connected part (OBJ group), recomputed independently."""
    kind, _, d, _, _ = scene
    Vf, Tf, gf = _obj_groups(d / "F.obj")
    Vp, Tp, gp = _obj_groups(d / "P.obj")
    assert sorted(gf) == sorted(gp)
    multi = [g for g in gf if g.count("_") == 2]
    worst = [-np.inf, -np.inf]
    for g in gf:
        l2f, linff, flf = _stretch(Vf, Tf, gf[g])
        l2p, linfp, _ = _stretch(Vp, Tp, gp[g])
        assert flf == 0, g
        assert l2f <= l2p + TOL and linff <= linfp + TOL, (g, l2f, l2p, linff, linfp)
        worst = [max(worst[0], l2f - l2p), max(worst[1], linff - linfp)]
    print("\n  corpus %s: %d parts (%d of multi-part parcels), max over parts of flatten - projection: "
          "L2 %.2e, Linf %.2e" % (kind, len(gf), len(multi), worst[0], worst[1]))
    if kind == "gentle":
        assert len(multi) == 2
