"""Headless QGIS fixtures for the plugin tests (QT_QPA_PLATFORM=offscreen).

Skipped as a whole, with the reason, when QGIS's Python bindings are not
installed.  The library is loaded from a private snapshot of
build/libterrascene.so.0 (see tests/python/conftest.py) unless
TERRASCENE_LIBRARY is set.
"""
import atexit
import os
import shutil
import sys
import tempfile

import pytest

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
PLUGIN_DIR = os.path.join(ROOT, "plugin")
SAMPLE = os.path.join(ROOT, "samples", "hilla")
os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
if not os.environ.get("XDG_RUNTIME_DIR"):
    _rt = "/tmp/runtime-%d" % os.getuid()
    os.makedirs(_rt, mode=0o700, exist_ok=True)
    os.environ["XDG_RUNTIME_DIR"] = _rt

_built = os.path.join(ROOT, "build", "libterrascene.so.0")
if not os.environ.get("TERRASCENE_LIBRARY") and os.path.exists(_built):
    _d = tempfile.mkdtemp(prefix="terrascene-lib-")
    shutil.copy(os.path.realpath(_built), os.path.join(_d, "libterrascene.so.0"))
    # the image module (OpenImageIO), which the library loads from beside itself
    _mod = os.path.join(ROOT, "build", "libterrascene_image.so.0")
    if os.path.exists(_mod):
        shutil.copy(_mod, os.path.join(_d, "libterrascene_image.so.0"))
    os.environ["TERRASCENE_LIBRARY"] = os.path.join(_d, "libterrascene.so.0")
    atexit.register(shutil.rmtree, _d, True)

sys.path[:0] = [PLUGIN_DIR, os.path.join(ROOT, "bindings", "python"),
                os.path.join(ROOT, "tests", "python"), "/usr/share/qgis/python/plugins"]

try:
    import qgis.core  # noqa: F401
    HAVE_QGIS = True
except ImportError:
    HAVE_QGIS = False

collect_ignore_glob = [] if HAVE_QGIS else ["test_*.py"]
if not HAVE_QGIS:
    sys.stderr.write("tests/plugin: SKIPPED: QGIS Python bindings (python3-qgis) are not "
                     "installed\n")

RENDER_SYMBOLS = ("trs_scene_build_tin", "trs_scene_flatten", "trs_scene_render",
                  "trs_camera_default", "trs_camera_orbit", "trs_camera_ortho",
                  "trs_render_opts_init", "trs_camera_init", "trs_scene_prepare_render")


def missing_symbols(names=RENDER_SYMBOLS):
    from terrascene import _lib
    return [n for n in names if not _lib.has(n)]


def needs_render():
    miss = missing_symbols()
    return pytest.mark.skipif(bool(miss), reason="core does not export %s yet" % ", ".join(miss))


@pytest.fixture(scope="session")
def qgis_app():
    from qgis.testing import start_app
    app = start_app()
    from processing.core.Processing import Processing
    Processing.initialize()
    return app


@pytest.fixture
def provider(qgis_app):
    from qgis.core import QgsApplication
    from terrascene_qgis.processing.provider import TerrasceneProvider
    reg = QgsApplication.processingRegistry()
    old = reg.providerById("terrascene")
    if old is not None:
        reg.removeProvider(old)
    prov = TerrasceneProvider()
    assert reg.addProvider(prov)
    yield prov
    reg.removeProvider(prov)


@pytest.fixture
def sample(tmp_path):
    """A private copy of samples/hilla (tests may write to it)."""
    if not os.path.exists(os.path.join(SAMPLE, "parcels.gpkg")):
        pytest.skip("samples/hilla is not generated yet")
    dst = tmp_path / "hilla"
    shutil.copytree(SAMPLE, str(dst))
    return dst


@pytest.fixture(autouse=True)
def _flush_deferred_deletes():
    """Delete what a test left to deleteLater() (docks, dialogs) and let the
    task manager finish, before the next test: widgets and tasks outliving
    the QApplication crashed the interpreter at its exit."""
    yield
    if not HAVE_QGIS:
        return
    import time
    from qgis.core import QgsApplication
    from qgis.PyQt.QtCore import QCoreApplication, QEvent
    t0 = time.time()
    while QgsApplication.taskManager().countActiveTasks() > 0 and time.time() - t0 < 60:
        QCoreApplication.processEvents()
        time.sleep(0.01)
    QCoreApplication.sendPostedEvents(None, QEvent.DeferredDelete)
    QCoreApplication.processEvents()


def pytest_sessionfinish(session, exitstatus):
    session.config._terrascene_exitstatus = int(exitstatus)


def pytest_unconfigure(config):
    """Leave without the interpreter's teardown (after pytest's summary),
    keeping pytest's status: with all plugin test files in one process the
    interpreter crashed (SIGSEGV) AFTER every test had passed, while tearing
    down Qt/QGIS objects (not reproducible under gdb, nor with any half of
    the files; QGIS 3.22).  TERRASCENE_PLUGIN_TESTS_TEARDOWN=1 keeps it."""
    if HAVE_QGIS and os.environ.get("TERRASCENE_PLUGIN_TESTS_TEARDOWN") != "1":
        import sys
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(getattr(config, "_terrascene_exitstatus", 0))
