"""ARCHITECTURE.md is the living map: every file it names exists, and every
core source file is on it (a file added without a place on the map fails)."""
import glob
import os
import re

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _named():
    text = open(os.path.join(ROOT, "ARCHITECTURE.md")).read()
    names = set()
    for tok in re.findall(r"[\w./-]+\.(?:c|h|cpp|py|md)\b", text):
        names.add(tok.strip("`.,;:()"))
    return text, names


def test_every_named_file_exists():
    _text, names = _named()
    missing = []
    for n in sorted(names):
        if n.startswith("../") or n.startswith("/shared/"):  # the team folder beside the clone
            continue
        if "/" in n:
            if not os.path.exists(os.path.join(ROOT, n)):
                missing.append(n)
        elif not glob.glob(os.path.join(ROOT, "**", n), recursive=True):
            missing.append(n)
    assert not missing, missing


def test_every_core_source_is_on_the_map():
    text, _names = _named()
    srcs = [os.path.basename(p) for p in glob.glob(os.path.join(ROOT, "core", "src", "*.c"))
            + glob.glob(os.path.join(ROOT, "core", "src", "*.cpp"))]
    absent = [s for s in sorted(srcs) if s not in text]
    assert not absent, absent
