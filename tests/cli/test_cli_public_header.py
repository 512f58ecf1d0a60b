"""The CLI commands that reach the library through terrascene.h alone
(issue 11 item 6): their own includes, followed through the CLI's headers,
name no private header of core/src.  ARCHITECTURE.md lists the CLI files
that still do (the names before the first ';' of that item); every
other CLI file must include none.

Run: /usr/bin/python3 -m pytest -q -p no:cacheprovider tests/cli/test_cli_public_header.py
GPL-2.0-or-later.
"""
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
CLI = ROOT / "core" / "cli"
PRIVATE = {p.name for p in (ROOT / "core" / "src").glob("*.h")}


def local_includes(path, seen=None):
    seen = set() if seen is None else seen
    for name in re.findall(r'^\s*#\s*include\s+"([^"]+)"', path.read_text(), re.M):
        if name in seen:
            continue
        seen.add(name)
        if (CLI / name).exists():
            local_includes(CLI / name, seen)
    return seen


def listed_in_architecture():
    arch = (ROOT / "ARCHITECTURE.md").read_text()
    if "CLI files still include private headers" not in arch:
        return set()  # none does
    section = arch[arch.index("CLI files still include private headers"):]
    section = section[:section.index("\n- ")] if "\n- " in section else section
    section = section.split(";")[0]  # the files named before the ';' still include them
    return set(re.findall(r"`([\w.]+\.c)`", section))


@pytest.mark.parametrize("name", sorted(p.name for p in CLI.glob("*.c")))
def test_cli_file_includes_private_headers_only_if_listed(name):
    inc = local_includes(CLI / name)
    private = sorted(inc & PRIVATE)
    listed = name in listed_in_architecture()
    if private:
        assert listed, f"{name} includes {private} but ARCHITECTURE.md does not list it"
    else:
        assert not listed, f"ARCHITECTURE.md lists {name}, which includes no private header"


@pytest.mark.parametrize("name", ["cmd_tin.c", "cmd_geodesic.c", "cmd_flatten.c", "cmd_compare.c",
                                  "compare_img.c", "cmd_export.c"])
def test_command_includes_only_the_public_header(name):
    inc = local_includes(CLI / name)
    assert "terrascene.h" in inc or name == "compare_img.c"
    assert not (inc & PRIVATE), sorted(inc & PRIVATE)


def test_cli_links_the_shared_library_which_exports_only_trs():
    """Issue 11 item 6: build/terrascene is linked against libterrascene.so
    (ldd names it) and the library's dynamic symbols are all trs_*."""
    import subprocess
    exe = ROOT / "build" / "terrascene"
    so = ROOT / "build" / "libterrascene.so"
    ldd = subprocess.run(["ldd", str(exe)], capture_output=True, text=True, check=True).stdout
    assert "libterrascene.so.0 =>" in ldd, ldd
    assert str((ROOT / "build").resolve()) in ldd.split("libterrascene.so.0 =>")[1].split("\n")[0]
    nm = subprocess.run(["nm", "-D", "--defined-only", str(so)], capture_output=True, text=True,
                        check=True).stdout
    names = [ln.split()[-1] for ln in nm.splitlines() if ln.strip() and ln.split()[1] in "TDBR"]
    assert names and all(n.startswith("trs_") for n in names), [n for n in names if not n.startswith("trs_")]
