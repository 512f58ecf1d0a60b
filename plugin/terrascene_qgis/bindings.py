"""Locate and import the ``terrascene`` bindings package.

Search order: the copy shipped inside the plugin (``ext/terrascene``, which
holds libterrascene.so.0 next to it, as the plugin zip has it), then an
importable ``terrascene`` (installed), then the source tree's
``bindings/python`` (running the plugin from a checkout).
"""
import importlib
import os
import sys

_HERE = os.path.dirname(os.path.abspath(__file__))
_EXT = os.path.join(_HERE, "ext")
_SRC = os.path.normpath(os.path.join(_HERE, "..", "..", "bindings", "python"))

_module = None


class BindingsUnavailable(ImportError):
    """The bindings or the shared library could not be loaded."""


def terrascene():
    """The imported ``terrascene`` module (raises BindingsUnavailable)."""
    global _module
    if _module is not None:
        return _module
    for path in (_EXT, None, _SRC):
        if path is not None:
            if not os.path.isdir(os.path.join(path, "terrascene")):
                continue
            if path not in sys.path:
                sys.path.insert(0, path)
        try:
            mod = importlib.import_module("terrascene")
        except ImportError:
            continue
        try:
            mod.version()
        except Exception as exc:  # the library did not load
            raise BindingsUnavailable(
                "terrascene: the native library could not be loaded (%s). This build is "
                "for Linux x86_64 with Debian's GDAL, PROJ and OpenImageIO." % exc) from exc
        _module = mod
        return mod
    raise BindingsUnavailable("terrascene: the Python bindings were not found (looked in %s, "
                              "the Python path and %s)" % (_EXT, _SRC))
