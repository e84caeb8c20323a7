# repose - plain Makefile; every flag can be overridden (CC=clang make).
# Layers, lower never including higher (make check-layers):
#   src/core  src/solve  src/job  src/io  src/cli   (headers: include/repose/<layer>/)
# src/cli/main.c is the binary; everything else is librepose.a; tools/ the scene generators.

CC      ?= cc
PKGS    ?= gdal hdf5 yaml-0.1 json-c cairo fontconfig libcrypto
OPT     ?= -O2 -g
CFLAGS  ?= $(OPT) -std=c11 -Wall -Wextra -Wshadow -Wno-unused-parameter
CPPFLAGS += -D_POSIX_C_SOURCE=200809L -D_DEFAULT_SOURCE -Iinclude -MMD -MP \
            $(shell pkg-config --cflags $(PKGS) 2>/dev/null)
LDLIBS  += $(shell pkg-config --libs $(PKGS) 2>/dev/null) -lhdf5_hl -lm
TEST_LDLIBS = $(shell pkg-config --libs cmocka 2>/dev/null)
BUILD   ?= build
# The commit the binary says it was built from (repose --version,
# summary.json, series.h5): git describe in a git checkout, else
# "unknown"; a packager may set it (make REPOSE_COMMIT=v0.1.0).
REPOSE_COMMIT ?= $(shell if git -C "$(CURDIR)" rev-parse --show-toplevel 2>/dev/null | grep -qx "$(CURDIR)"; then git -C "$(CURDIR)" describe --always --dirty 2>/dev/null; fi)
ifeq ($(strip $(REPOSE_COMMIT)),)
REPOSE_COMMIT := unknown
endif

LAYERS   := core solve job io cli
LIB_SRC  := $(filter-out src/cli/main.c,$(foreach l,$(LAYERS),$(wildcard src/$(l)/*.c)))
LIB_OBJ  := $(LIB_SRC:src/%.c=$(BUILD)/obj/%.o)
TEST_SRC := $(wildcard tests/unit/test_*.c)
TEST_BIN := $(TEST_SRC:tests/unit/%.c=$(BUILD)/tests/%)
SCENE_SRC := $(wildcard tests/scenes/scene_*.c)
SCENE_BIN := $(SCENE_SRC:tests/scenes/%.c=$(BUILD)/tests/%)
TOOL_SRC := $(wildcard tools/*.c)
TOOL_BIN := $(TOOL_SRC:tools/%.c=$(BUILD)/%)

# keep the objects of test and tool binaries (make deletes intermediates)
.SECONDARY:

.PHONY: all test check-long unit scenes demo deps data bench bench-sand-window bench-tables stability asan valgrind \
        clean fuzz check-layers install uninstall docs-images

all: $(BUILD)/repose $(TOOL_BIN)

$(BUILD)/obj/%.o: src/%.c
	@mkdir -p $(dir $@)
	$(CC) $(CPPFLAGS) $(CFLAGS) -c $< -o $@

$(BUILD)/obj/tools/%.o: tools/%.c
	@mkdir -p $(dir $@)
	$(CC) $(CPPFLAGS) $(CFLAGS) -c $< -o $@

$(BUILD)/obj/tests/%.o: tests/unit/%.c
	@mkdir -p $(dir $@)
	$(CC) $(CPPFLAGS) $(CFLAGS) -c $< -o $@

$(BUILD)/obj/scenes/%.o: tests/scenes/%.c
	@mkdir -p $(dir $@)
	$(CC) $(CPPFLAGS) -Itests/scenes $(CFLAGS) -c $< -o $@

$(BUILD)/tests/scene_%: $(BUILD)/obj/scenes/scene_%.o $(BUILD)/librepose.a
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) $(LDFLAGS) $^ $(TEST_LDLIBS) $(LDLIBS) -o $@

# version.o alone carries the commit, and is rebuilt when it changes.
$(BUILD)/commit.stamp: FORCE
	@mkdir -p $(BUILD)
	@echo '$(REPOSE_COMMIT)' | cmp -s - $@ 2>/dev/null || echo '$(REPOSE_COMMIT)' > $@
$(BUILD)/obj/cli/version.o: $(BUILD)/commit.stamp
$(BUILD)/obj/cli/version.o: CPPFLAGS += -DREPOSE_COMMIT='"$(REPOSE_COMMIT)"'
FORCE:

$(BUILD)/librepose.a: $(LIB_OBJ)
	@rm -f $@
	ar rcs $@ $^

$(BUILD)/repose: $(BUILD)/obj/cli/main.o $(BUILD)/librepose.a
	$(CC) $(CFLAGS) $(LDFLAGS) $^ $(LDLIBS) -o $@

$(BUILD)/%: $(BUILD)/obj/tools/%.o $(BUILD)/librepose.a
	$(CC) $(CFLAGS) $(LDFLAGS) $^ $(LDLIBS) -o $@

$(BUILD)/tests/%: $(BUILD)/obj/tests/%.o $(BUILD)/librepose.a
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) $(LDFLAGS) $^ $(TEST_LDLIBS) $(LDLIBS) -o $@

# The scene DEMs are generated, not stored: data/ is rebuilt from tools/.
data: $(BUILD)/mkdem
	@mkdir -p data
	$(BUILD)/mkdem all data

# make test: the quick set, under 5 minutes on 2 cores: cmocka unit tests,
# then the scene and script tests that drive the binary, long cases skipped.
# One line per program (cases, wall time), every output kept in
# $(BUILD)/test-logs/NAME.log; the last line is "N passed, N failed,
# N skipped", counting cases (tests/README.md).
test: all $(TEST_BIN) $(SCENE_BIN) data
	@BUILD=$(BUILD) sh tests/run_all.sh $(TEST_BIN)

# make check-long: the long cases (over about 20 s each; REPOSE_LONG=1),
# with the quick cases of the programs that hold them.  Logs in
# $(BUILD)/test-logs/long/.  CI runs it after make test.
check-long: all $(SCENE_BIN) data
	@BUILD=$(BUILD) sh tests/run_all.sh --long

unit: $(TEST_BIN)
	@for t in $(TEST_BIN); do $$t || exit 1; done

# make check-layers: includes follow core < solve < job < io < cli, the outside
# libraries stay in their adapters, no function in src/ is over 120 lines.
check-layers:
	@sh tools/check-layers.sh

# make demo: installs what is missing (Debian), builds, runs config/demo.yaml.
demo:
	@sh .ci/install-deps
	@$(MAKE) --no-print-directory all data
	$(BUILD)/repose run config/demo.yaml

deps:
	@sh .ci/install-deps

# The bench and the failure map use Debian's python3 (python3-gdal,
# python3-numpy) and gnuplot-nox: make deps installs them.
PY ?= $(shell test -x /usr/bin/python3 && echo /usr/bin/python3 || echo python3)

# make bench: the charts of bench/README.md (accuracy_vs_time, grid_refinement,
# scaling: CSV, PNG and SVG in build/bench/, the PNGs copied to docs/img/) in
# 21 minutes, then the water-at-scale table (bench/water_scale.sh, about 7):
# within 30 minutes.  BENCH=quick: the charts only, within 5.
bench: all data
	@BUILD=$(BUILD) BENCH=$(BENCH) $(PY) bench/bench.py
	@[ "$(BENCH)" = quick ] || BUILD=$(BUILD) sh bench/water_scale.sh

# make bench-sand-window: sand's active window on a 1024 x 1024 crop of a
# real DEM (../shared/data), 24 steps, solver.window auto (median of 3 runs,
# about a minute; TOLERANCE=1e-5 about three) against off (one run under
# --timeout, TIMEOUT_OFF s, default 900, which is most of its time).
bench-sand-window: all
	@BUILD=$(BUILD) sh bench/sand_window.sh

# make bench-tables: the earlier per-scene tables (water.csv, sand.csv, fill
# against richdem's rates; run.sh ends with water_scale.sh), not part of make
# bench's 30 minutes.
bench-tables: all data
	@BUILD=$(BUILD) sh bench/run.sh
	@BUILD=$(BUILD) sh bench/sand.sh
	@BUILD=$(BUILD) sh bench/alg.sh
	@BUILD=$(BUILD) sh bench/memory.sh

# make stability: the failure map (build/bench/stability.csv, .md, .png);
# exits non-zero when a cell is silent-wrong or failed.
stability: all data
	@BUILD=$(BUILD) $(PY) bench/stability.py

# make asan: the quick set (make test) built with ASan + UBSan in build-asan/.
asan:
	$(MAKE) BUILD=build-asan OPT="-O1 -g -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined" \
	    LDFLAGS="-fsanitize=address,undefined" test

# make valgrind: the scene and script tests with build/repose under valgrind.
valgrind: all $(SCENE_BIN) data
	@BUILD=$(BUILD) VALGRIND=1 sh tests/run_all.sh --scenes-only

# make fuzz: libFuzzer targets for the job parser and the DEM reader, built
# with clang (ASan + UBSan) in build-fuzz/, each run FUZZ_SECONDS on the seed
# corpus in tests/fuzz/corpus/ (new inputs go to build-fuzz/corpus-*/,
# crashes to build-fuzz/crash-*).  Not part of make test.
FUZZ_CC      ?= clang
FUZZ_BUILD   ?= build-fuzz
FUZZ_SECONDS ?= 60
FUZZ_CFLAGS  ?= -O1 -g -std=c11 -fno-omit-frame-pointer -fsanitize=address,undefined \
                -fno-sanitize-recover=undefined -DRP_JOB_GLOB_MAX_ENTRIES=5000
FUZZ_JOB_SRC := $(wildcard src/job/*.c) src/core/status.c
FUZZ_DEM_SRC := src/io/raster_gdal.c src/io/gdal_scope.c src/core/status.c src/core/georef.c

$(FUZZ_BUILD)/fuzz_job: tests/fuzz/fuzz_job.c $(FUZZ_JOB_SRC) $(wildcard src/job/*.h include/repose/*/*.h)
	@mkdir -p $(dir $@)
	$(FUZZ_CC) $(CPPFLAGS) $(FUZZ_CFLAGS) -fsanitize=fuzzer tests/fuzz/fuzz_job.c \
	    $(FUZZ_JOB_SRC) $(LDLIBS) -o $@

$(FUZZ_BUILD)/fuzz_dem: tests/fuzz/fuzz_dem.c $(FUZZ_DEM_SRC) $(wildcard include/repose/*/*.h)
	@mkdir -p $(dir $@)
	$(FUZZ_CC) $(CPPFLAGS) $(FUZZ_CFLAGS) -fsanitize=fuzzer tests/fuzz/fuzz_dem.c \
	    $(FUZZ_DEM_SRC) $(LDLIBS) -o $@

fuzz: $(FUZZ_BUILD)/fuzz_job $(FUZZ_BUILD)/fuzz_dem
	@mkdir -p $(FUZZ_BUILD)/corpus-job $(FUZZ_BUILD)/corpus-dem
	$(FUZZ_BUILD)/fuzz_job -max_total_time=$(FUZZ_SECONDS) -timeout=10 -rss_limit_mb=2048 \
	    -dict=tests/fuzz/job.dict -artifact_prefix=$(FUZZ_BUILD)/ $(FUZZ_BUILD)/corpus-job \
	    tests/fuzz/corpus/job
	$(FUZZ_BUILD)/fuzz_dem -max_total_time=$(FUZZ_SECONDS) -timeout=10 -rss_limit_mb=2048 \
	    -max_len=65536 -artifact_prefix=$(FUZZ_BUILD)/ $(FUZZ_BUILD)/corpus-dem tests/fuzz/corpus/dem

# make install PREFIX=/usr/local DESTDIR=: the binary, the man page
# repose(1) (docs/repose.1, written in mdoc), the bash completion and
# config/reference.yaml under share/repose/.  make uninstall removes
# exactly these files (and the folders it made, when empty).
PREFIX  ?= /usr/local
DESTDIR ?=
INSTALLED := $(DESTDIR)$(PREFIX)/bin/repose $(DESTDIR)$(PREFIX)/share/man/man1/repose.1 \
             $(DESTDIR)$(PREFIX)/share/bash-completion/completions/repose \
             $(DESTDIR)$(PREFIX)/share/repose/reference.yaml

install: $(BUILD)/repose
	install -d $(DESTDIR)$(PREFIX)/bin $(DESTDIR)$(PREFIX)/share/man/man1 \
	    $(DESTDIR)$(PREFIX)/share/bash-completion/completions $(DESTDIR)$(PREFIX)/share/repose
	install -m 755 $(BUILD)/repose $(DESTDIR)$(PREFIX)/bin/repose
	install -m 644 docs/repose.1 $(DESTDIR)$(PREFIX)/share/man/man1/repose.1
	install -m 644 completions/repose.bash $(DESTDIR)$(PREFIX)/share/bash-completion/completions/repose
	install -m 644 config/reference.yaml $(DESTDIR)$(PREFIX)/share/repose/reference.yaml

uninstall:
	rm -f $(INSTALLED)
	-rmdir $(DESTDIR)$(PREFIX)/share/repose 2>/dev/null

# make docs-images: the README's pictures, made from a shipped job
# (config/demo.yaml), not by hand: one water quicklook and timeseries.png
# into docs/img/ (committed).
docs-images: all data
	@rm -rf $(BUILD)/docs-images
	$(BUILD)/repose run config/demo.yaml --quiet --set output.dir=$(CURDIR)/$(BUILD)/docs-images \
	    --set time.start=2024-06-01T06:00:00Z
	@mkdir -p docs/img
	cp $(BUILD)/docs-images/quicklook_004.png docs/img/demo_quicklook.png
	cp $(BUILD)/docs-images/timeseries.png docs/img/demo_timeseries.png

clean:
	rm -rf build build-asan build-fuzz

-include $(LIB_OBJ:.o=.d) $(BUILD)/obj/cli/main.d $(wildcard $(BUILD)/obj/tests/*.d) \
         $(wildcard $(BUILD)/obj/tools/*.d) $(wildcard $(BUILD)/obj/scenes/*.d)
