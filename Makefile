# terrascene - top-level Makefile (the front door).  GPL-2.0-or-later.
#
#   make            library build/libterrascene.so and CLI build/terrascene
#   make deps       install missing Debian packages (root), else print the line
#   make test       C tests, ASan+UBSan C tests, CLI and Python/QGIS tests
#   make test SUITE=tin   one C test suite (tests/c/test_tin.c)
#   make test-asan  ASan+UBSan build of the C tests
#   make test-faults full-disk (tmpfs, or RLIMIT_FSIZE) and kill -9 tests of every write path
#   make bench      benchmarks (tests/bench), figures and ratios; never fails on timing
#   make demo       runs the main job on samples/hilla into out/, and compare on samples/steep
#   make install    PREFIX=/usr/local DESTDIR=
#   make plugin-zip build/terrascene_qgis.zip
#   make check-header, make clean

PREFIX ?= /usr/local
DESTDIR ?=
CC ?= cc
CXX ?= g++
PYTHON ?= /usr/bin/python3
SUITE ?=

DEB_BUILD := build-essential pkg-config libgdal-dev libproj-dev libopenimageio-dev libsqlite3-dev zlib1g-dev
DEB_TEST  := gdal-bin python3-numpy python3-scipy python3-gdal python3-pytest qgis python3-qgis python3-pil \
             qgis-providers xvfb x11-apps imagemagick valgrind libembree-dev libcgal-dev libeigen3-dev \
             chromium
PKGS := gdal proj OpenImageIO sqlite3

VERSION := 0.1.0
SOMAJOR := 0

PKG_CFLAGS = $(shell pkg-config --cflags $(PKGS) 2>/dev/null)
PKG_LIBS   = $(shell pkg-config --libs $(PKGS) 2>/dev/null)
# libterrascene.so links SQLite and zlib only: GDAL and PROJ are dlopen'ed on
# first use by their SONAMEs, read here from the development libraries
# (core/src/gdal_lazy.c); OpenImageIO is linked by the image module
# build/libterrascene_image.so.0, dlopen'ed on first image use
LIB_PKG_LIBS = $(shell pkg-config --libs sqlite3 zlib 2>/dev/null)
# $(call devlib_of,PKG,libX.so): the library the linker would take for -lX
# (pkg-config's libdir first, then the compiler's search path); its SONAME
# (objdump -p) is what gdal_lazy.c opens, rebuilt when the library changes
devlib_of = $(shell f=$$(pkg-config --variable=libdir $(1) 2>/dev/null)/$(2); [ -e "$$f" ] || \
  f=$$($(CC) -print-file-name=$(2)); echo "$$f")
soname_of = $(shell objdump -p "$(1)" 2>/dev/null | awk '/SONAME/ {print $$2}')
GDAL_DEVLIB := $(call devlib_of,gdal,libgdal.so)
PROJ_DEVLIB := $(call devlib_of,proj,libproj.so)
GDAL_SONAME := $(call soname_of,$(GDAL_DEVLIB))
PROJ_SONAME := $(call soname_of,$(PROJ_DEVLIB))
MOD_PKG_LIBS = $(shell pkg-config --libs OpenImageIO 2>/dev/null)

WARN := -Wall -Wextra -Wpedantic -Werror -Wshadow
OPT ?= -O2 -g
ARCH ?= -march=x86-64-v2
CFLAGS_ALL = -std=c11 -D_POSIX_C_SOURCE=200809L $(OPT) $(ARCH) -fPIC -pthread $(WARN) \
             -fvisibility=hidden -DTRS_BUILDING -Icore/include -Icore/src $(PKG_CFLAGS)
CXXFLAGS_ALL = -std=c++17 $(OPT) $(ARCH) -fPIC -Wall -Wextra -Wpedantic -Werror \
             -fvisibility=hidden -DTRS_BUILDING -Icore/include -Icore/src $(PKG_CFLAGS)
LDLIBS_ALL = $(PKG_LIBS) -lz -lstdc++ -lm -pthread
SAN_LIBS = $(filter -fsanitize=%,$(LDLIBS_ALL))

B := build
LIB_C   := $(sort $(wildcard core/src/*.c))
LIB_CXX := core/src/io_image.cpp
CLI_C   := $(sort $(wildcard core/cli/*.c))
TEST_C  := $(sort $(wildcard tests/c/test_*.c))
BENCH_C := $(sort $(wildcard tests/bench/bench_*.c))

# LIB_O: the shared library (image_module.o loads the image module MOD_O);
# AR_O: the static archive, which links io_image.cpp directly (io_image.o)
# instead of the loader, so programs linking it need no module beside them
LIB_O  := $(LIB_C:core/src/%.c=$(B)/obj/%.o)
MOD_O  := $(B)/obj/io_image_mod.o
AR_O   := $(filter-out $(B)/obj/image_module.o,$(LIB_O)) $(LIB_CXX:core/src/%.cpp=$(B)/obj/%.o)
CLI_O  := $(CLI_C:core/cli/%.c=$(B)/obj/cli/%.o)
TESTS  := $(TEST_C:tests/c/%.c=$(B)/tests/%)
BENCHES:= $(BENCH_C:tests/bench/%.c=$(B)/bench/%)

SO      := $(B)/libterrascene.so.$(VERSION)
MOD_SO  := $(B)/libterrascene_image.so.0
AR_LIB  := $(B)/libterrascene.a

.PHONY: web-deps all deps check-test-deps test test-c test-asan test-faults test-valgrind test-cli test-python test-plugin bench demo install \
        plugin-zip check-header clean check-deps
.DEFAULT_GOAL := all

all: check-deps $(B)/libterrascene.so $(MOD_SO) $(B)/terrascene

# ---- dependencies -------------------------------------------------------
check-deps:
	@sh tests/tools/deps.sh $(DEB_BUILD)

check-test-deps:
	@sh tests/tools/deps.sh $(DEB_BUILD) $(DEB_TEST)

deps:
	@sh tests/tools/deps.sh $(DEB_BUILD) $(DEB_TEST)

# ---- library ------------------------------------------------------------
$(B)/obj/%.o: core/src/%.c core/include/terrascene.h $(wildcard core/src/*.h)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS_ALL) -c $< -o $@

$(B)/obj/%.o: core/src/%.cpp core/include/terrascene.h $(wildcard core/src/*.h)
	@mkdir -p $(dir $@)
	$(CXX) $(CXXFLAGS_ALL) -c $< -o $@

$(B)/obj/io_image_mod.o: core/src/io_image.cpp core/include/terrascene.h $(wildcard core/src/*.h)
	@mkdir -p $(dir $@)
	$(CXX) $(CXXFLAGS_ALL) -DTRS_IMAGE_MODULE -c $< -o $@

$(B)/obj/image_module.o: CFLAGS_ALL += -DTRS_IMAGE_MODULE_DIR='"$(PREFIX)/lib"'
$(B)/obj/gdal_lazy.o: CFLAGS_ALL += -DTRS_GDAL_SONAME_BUILT='"$(GDAL_SONAME)"' -DTRS_PROJ_SONAME_BUILT='"$(PROJ_SONAME)"'
$(B)/obj/gdal_lazy.o: Makefile $(wildcard $(GDAL_DEVLIB) $(PROJ_DEVLIB))

$(SO): $(LIB_O)
	$(CC) -shared -Wl,-soname,libterrascene.so.$(SOMAJOR) -Wl,--no-undefined -Wl,--version-script=core/terrascene.map \
	  -o $@ $(LIB_O) $(LIB_PKG_LIBS) -ldl -lm -pthread $(SAN_LIBS)

# the image module: io_image.cpp + OpenImageIO; exports trs_image_module_open only
$(MOD_SO): $(MOD_O)
	$(CXX) -shared -Wl,-soname,libterrascene_image.so.0 -Wl,--no-undefined -o $@ $(MOD_O) \
	  $(MOD_PKG_LIBS) -lm -pthread $(SAN_LIBS)

$(B)/libterrascene.so.$(SOMAJOR): $(SO)
	ln -sf libterrascene.so.$(VERSION) $@
$(B)/libterrascene.so: $(B)/libterrascene.so.$(SOMAJOR)
	ln -sf libterrascene.so.$(SOMAJOR) $@

$(AR_LIB): $(AR_O)
	rm -f $@ && ar rcs $@ $(AR_O)

# ---- CLI: a thin front on the shared library --------------------------------
# compiled with the public header only (-Icore/include, no core/src: a private
# include fails to build) and linked against libterrascene.so (found beside
# the binary, or in ../lib once installed)
CLI_CFLAGS = -std=c11 -D_POSIX_C_SOURCE=200809L $(OPT) $(ARCH) -pthread $(WARN) -Icore/include -Icore/cli
$(B)/obj/cli/%.o: core/cli/%.c core/include/terrascene.h $(wildcard core/cli/*.h)
	@mkdir -p $(dir $@)
	$(CC) $(CLI_CFLAGS) -c $< -o $@

$(B)/terrascene: $(CLI_O) $(B)/libterrascene.so
	$(CC) -o $@ $(CLI_O) -L$(B) -lterrascene -Wl,-rpath,'$$ORIGIN:$$ORIGIN/../lib' -lm -pthread \
	  $(SAN_LIBS)

# ---- Intel Embree reference (optional: only where libembree-dev is installed) --
# build/tools/embree_ref: the reference ray caster of tests/cli/test_embree_cli.py.
EMBREE_H := $(wildcard /usr/include/embree3/rtcore.h)
ifneq ($(EMBREE_H),)
EMBREE_REF    := $(B)/tools/embree_ref
EMBREE_CFLAGS := -DTRS_HAVE_EMBREE
EMBREE_LIBS   := -lembree3
endif

$(B)/tools/embree_ref: tests/tools/embree_ref.c tests/tools/embree_cast.h
	@mkdir -p $(dir $@)
	$(CC) -std=c11 -D_POSIX_C_SOURCE=200809L $(OPT) $(ARCH) $(WARN) -o $@ $< -lembree3 -lm

# ---- CGAL ARAP reference (optional: only where libcgal-dev + libeigen3-dev are) --
# build/tools/cgal_arap_ref: CGAL's ARAP_parameterizer_3 on an OBJ, the flattening
# reference of tests/cli/test_cgal_arap_cli.py and bench_flatten (test/bench only).
CGAL_H := $(wildcard /usr/include/CGAL/Surface_mesh_parameterization/ARAP_parameterizer_3.h)
EIGEN_H := $(wildcard /usr/include/eigen3/Eigen/Sparse)
ifneq ($(CGAL_H),)
ifneq ($(EIGEN_H),)
CGAL_REF := $(B)/tools/cgal_arap_ref
endif
endif

$(B)/tools/cgal_arap_ref: tests/tools/cgal_arap_ref.cpp
	@mkdir -p $(dir $@)
	$(CXX) -std=c++17 -O2 -DNDEBUG -DCGAL_EIGEN3_ENABLED -I/usr/include/eigen3 $(ARCH) -Wall -Wextra -Wpedantic \
	  -Werror -o $@ $<

# ---- C tests --------------------------------------------------------------
TEST_SUPPORT := $(wildcard tests/c/support_*.c)
$(B)/tests/%: tests/c/%.c tests/c/tcheck.h $(TEST_SUPPORT) $(AR_LIB)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS_ALL) -Itests/c -o $@ $< $(TEST_SUPPORT) $(AR_LIB) $(LDLIBS_ALL)

# suites that compile the CLI's OBJ reader in (#include "../../core/cli/objload.c")
$(B)/tests/test_objload $(B)/tests/test_fmm: core/cli/objload.c core/cli/objload.h

ifeq ($(SUITE),)
RUN_TESTS := $(TESTS)
else
RUN_TESTS := $(B)/tests/test_$(SUITE)
endif

test-c: all $(RUN_TESTS)
	@sh tests/tools/run_c_tests.sh $(RUN_TESTS)

test-asan:
	$(MAKE) --no-print-directory B=build/asan OPT="-O1 -g -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all" \
	  LDLIBS_ALL="$(LDLIBS_ALL) -fsanitize=address,undefined" SUITE=$(SUITE) ASAN=1 test-c

# valgrind over the C tests (slow; not part of `make test`).  OpenImageIO's
# libhwy cannot start under valgrind, so these binaries link an image-I/O
# stand-in (tests/tools/vg_image_stub.c) instead of io_image.cpp.
VG_TESTS := $(patsubst tests/c/%.c,$(B)/vg/%,$(if $(SUITE),tests/c/test_$(SUITE).c,$(TEST_C)))
$(B)/vg/%: tests/c/%.c tests/c/tcheck.h $(TEST_SUPPORT) tests/tools/vg_image_stub.c $(AR_LIB)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS_ALL) -Itests/c -o $@ $< $(TEST_SUPPORT) tests/tools/vg_image_stub.c $(AR_LIB) \
	  -Wl,--as-needed $(LDLIBS_ALL)

test-valgrind: all $(VG_TESTS)
	@fail=0; for t in $(VG_TESTS); do echo "== valgrind $$t"; \
	  valgrind -q --error-exitcode=99 --leak-check=full --errors-for-leak-kinds=definite \
	    --suppressions=tests/tools/valgrind.supp $$t || fail=1; done; exit $$fail

# ---- npm packages (pinned in core/web/package.json + package-lock.json): three.js
# for the exported web page's viewer, the Khronos glTF Validator for the tests.
WEB_NODE := core/web/node_modules/.package-lock.json
$(WEB_NODE): core/web/package.json core/web/package-lock.json
	@if command -v npm >/dev/null 2>&1; then cd core/web && npm ci --no-audit --no-fund; \
	  else echo "npm not found: the export tests that need node packages will say so"; fi
# build/web: the viewer files every `export --web` copies (the library's
# default web assets folder, TRS_WEB_DIR; TERRASCENE_WEB_DIR overrides it)
WEB_OUT := $(B)/web
WEB_ASSETS := $(WEB_OUT)/index.html $(WEB_OUT)/viewer.js $(WEB_OUT)/three.min.js $(WEB_OUT)/three.LICENSE
$(WEB_OUT)/index.html $(WEB_OUT)/viewer.js: $(WEB_OUT)/%: core/web/%
	@mkdir -p $(dir $@)
	cp $< $@
$(WEB_OUT)/three.min.js: $(WEB_NODE)
	@mkdir -p $(dir $@)
	@if [ -f core/web/node_modules/three/build/three.min.js ]; then cp core/web/node_modules/three/build/three.min.js $@; fi
$(WEB_OUT)/three.LICENSE: $(WEB_NODE)
	@mkdir -p $(dir $@)
	@if [ -f core/web/node_modules/three/LICENSE ]; then cp core/web/node_modules/three/LICENSE $@; fi
web-deps: $(WEB_NODE) $(WEB_ASSETS)
$(B)/obj/export_web.o: CFLAGS_ALL += -DTRS_WEB_DIR='"$(abspath $(WEB_OUT))"' \
                                      -DTRS_WEB_DIR_INSTALLED='"$(PREFIX)/share/terrascene/web"'

test-cli: all web-deps $(EMBREE_REF) $(CGAL_REF)
	$(PYTHON) -m pytest -q -p no:cacheprovider tests/cli

# full-disk scans and kill -9 loops over every write path (tests/faults);
# a few minutes; .ci/run runs it after make test
test-faults: all
	$(PYTHON) -m pytest -q -p no:cacheprovider tests/faults

test-python: all
	$(PYTHON) -m pytest -q -p no:cacheprovider tests/python

test-plugin: all
	@sh tests/tools/run_plugin_tests.sh

ifeq ($(SUITE),)
test: check-test-deps
	@$(MAKE) --no-print-directory test-c
	@$(MAKE) --no-print-directory test-asan
	@$(MAKE) --no-print-directory test-cli
	@$(MAKE) --no-print-directory test-python
	@$(MAKE) --no-print-directory test-plugin
else
test: test-c
endif

# ---- benchmarks -------------------------------------------------------------
$(B)/bench/%: tests/bench/%.c tests/bench/bench_terrain.h $(AR_LIB)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS_ALL) -O3 -Itests/c -o $@ $< $(AR_LIB) $(LDLIBS_ALL)

# bench_scenefile builds its parcels with the tests' WKB helper.
$(B)/bench/bench_scenefile: tests/bench/bench_scenefile.c tests/c/support_wkb.c $(AR_LIB)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS_ALL) -O3 -Itests/c -o $@ $< tests/c/support_wkb.c $(AR_LIB) $(LDLIBS_ALL)

# bench_embree measures Intel Embree beside our renderer when its header is
# there (-DTRS_HAVE_EMBREE, -lembree3); without it, it says so and exits 0.
$(B)/bench/bench_embree: tests/bench/bench_embree.c tests/tools/embree_cast.h tests/bench/bench_terrain.h $(AR_LIB)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS_ALL) -O3 $(EMBREE_CFLAGS) -Itests/c -o $@ $< $(AR_LIB) $(LDLIBS_ALL) $(EMBREE_LIBS)

# build/tools/cgal_cdt_ref: CGAL's constrained Delaunay triangulation, the
# reference bench_tin compares time and memory with (tests only; built when
# the CGAL header is installed, Debian libcgal-dev).
CGAL_CDT_REF := $(if $(wildcard /usr/include/CGAL/Constrained_Delaunay_triangulation_2.h),$(B)/tools/cgal_cdt_ref)
$(B)/tools/cgal_cdt_ref: tests/tools/cgal_cdt_ref.cpp
	@mkdir -p $(dir $@)
	$(CXX) -std=c++17 -O2 -DNDEBUG -Wall -Wextra -Werror -o $@ $< -lgmp -lmpfr

bench: all $(BENCHES) $(EMBREE_REF) $(CGAL_REF) $(CGAL_CDT_REF)
	@for b in $(BENCHES); do echo "== $$b"; $$b || echo "(benchmark $$b exited $$?)"; done
	@echo "== tests/bench/bench_plugin_orbit.py (the plugin dock's orbit frame time)"; \
	  TERRASCENE_LIBRARY=$(CURDIR)/$(B)/libterrascene.so.0 QT_QPA_PLATFORM=offscreen \
	  $(PYTHON) tests/bench/bench_plugin_orbit.py || echo "(bench_plugin_orbit exited $$?)"

# ---- demo -------------------------------------------------------------------
demo: all
	@sh tests/tools/demo.sh

# ---- install ----------------------------------------------------------------
install: all
	install -d $(DESTDIR)$(PREFIX)/include $(DESTDIR)$(PREFIX)/lib/pkgconfig $(DESTDIR)$(PREFIX)/bin
	install -m 644 core/include/terrascene.h $(DESTDIR)$(PREFIX)/include/terrascene.h
	install -m 755 $(SO) $(DESTDIR)$(PREFIX)/lib/libterrascene.so.$(VERSION)
	install -m 755 $(MOD_SO) $(DESTDIR)$(PREFIX)/lib/libterrascene_image.so.0
	ln -sf libterrascene.so.$(VERSION) $(DESTDIR)$(PREFIX)/lib/libterrascene.so.$(SOMAJOR)
	ln -sf libterrascene.so.$(SOMAJOR) $(DESTDIR)$(PREFIX)/lib/libterrascene.so
	install -m 755 $(B)/terrascene $(DESTDIR)$(PREFIX)/bin/terrascene
	sed -e 's|@PREFIX@|$(PREFIX)|g' -e 's|@VERSION@|$(VERSION)|g' core/terrascene.pc.in \
	  > $(DESTDIR)$(PREFIX)/lib/pkgconfig/terrascene.pc
	@if [ -f $(WEB_OUT)/three.min.js ]; then install -d $(DESTDIR)$(PREFIX)/share/terrascene/web && \
	  install -m 644 $(WEB_ASSETS) $(DESTDIR)$(PREFIX)/share/terrascene/web/; \
	  else echo "install: no web viewer files (make web-deps): export --web will need TERRASCENE_WEB_DIR"; fi

# ---- plugin zip ---------------------------------------------------------------
plugin-zip: all
	@sh tests/tools/plugin_zip.sh

check-header:
	$(CC) -std=c11 $(WARN) -fsyntax-only -x c core/include/terrascene.h
	$(CXX) -std=c++17 -Wall -Wextra -Werror -fsyntax-only -x c++ core/include/terrascene.h

clean:
	rm -rf build out tests/scratch
