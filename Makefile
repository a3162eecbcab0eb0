# libsonarmap, firmware_sim, the Python bridge and their tests.
# Every tool can be overridden: make CC=clang PYTHON=python3.12

ifeq ($(origin CC),default)
CC      = gcc
endif
AR      ?= ar
PYTHON  ?= python3
VENV    ?= .venv
BUILD   ?= build

WARN_TEST = -std=c99 -Wall -Wextra -Werror -pedantic -Wmissing-prototypes -Wshadow
WARN     = -std=c99 -Wall -Wextra -Werror -pedantic -Wmissing-prototypes \
           -Wshadow -Wdouble-promotion
CFLAGS  ?= -O2
CPPFLAGS += -Iinclude
ALL_CFLAGS = $(WARN) $(CFLAGS) -fPIC

LIB_SRC  = $(wildcard src/*.c)
LIB_OBJ  = $(LIB_SRC:src/%.c=$(BUILD)/obj/%.o)
LIB_HDR  = include/sonarmap.h src/sm_internal.h

VPY      = $(VENV)/bin/python
STAMP    = $(VENV)/.sonarbridge-installed
# What the installed package is built from (setup.py compiles the library
# and firmware_sim into it and copies the worlds).
PY_SRC   = $(shell find python -name '*.py' -o -name '*.toml' | grep -v '/build/') \
           pyproject.toml setup.py MANIFEST.in $(FWSIM_SRC) firmware_sim/fwsim.h $(SIM_SRC) sim/sim.h \
           $(wildcard worlds/*.yaml worlds/*.pgm worlds/*.csv)

.PHONY: all lib test test-c test-py demo help clean soak install uninstall

all: lib $(BUILD)/firmware_sim ## build the libraries and build/firmware_sim

lib: $(BUILD)/libsonarmap.so $(BUILD)/libsonarmap.a

# sim/: the simulated world and sonar (host C99, over the library) that
# firmware_sim, bench and the C tests link as build/libsim.a.
SIM_SRC  = $(wildcard sim/*.c)
SIM_OBJ  = $(SIM_SRC:sim/%.c=$(BUILD)/obj/sim/%.o)
SIM_LIB  = $(BUILD)/libsim.a $(BUILD)/libsonarmap.a
SIM_CPPFLAGS = $(CPPFLAGS) -Isim

$(BUILD)/obj/sim/%.o: sim/%.c sim/sim.h include/sonarmap.h
	@mkdir -p $(dir $@)
	$(CC) $(SIM_CPPFLAGS) $(WARN) $(CFLAGS) -c $< -o $@

$(BUILD)/libsim.a: $(SIM_OBJ)
	$(AR) rcs $@ $^

# firmware_sim is a host tool: POSIX (pseudo-terminals, termios, inotify).
FWSIM_SRC = $(wildcard firmware_sim/*.c)
$(BUILD)/firmware_sim: $(FWSIM_SRC) firmware_sim/fwsim.h sim/sim.h $(SIM_LIB)
	$(CC) $(SIM_CPPFLAGS) $(WARN) $(CFLAGS) -D_POSIX_C_SOURCE=200809L $(FWSIM_SRC) \
	    $(SIM_LIB) -lm -o $@

$(BUILD)/obj/%.o: src/%.c $(LIB_HDR)
	@mkdir -p $(dir $@)
	$(CC) $(CPPFLAGS) $(ALL_CFLAGS) -c $< -o $@

$(BUILD)/libsonarmap.a: $(LIB_OBJ)
	$(AR) rcs $@ $^

$(BUILD)/libsonarmap.so: $(LIB_OBJ)
	$(CC) -shared -o $@ $^ -lm

# ---- tests -----------------------------------------------------------------

C_TESTS = $(BUILD)/test_core $(BUILD)/test_frame $(BUILD)/test_safety $(BUILD)/example_minimal \
          $(BUILD)/test_sim

# ref/: independent references (the paper's Algorithm 1) that the tests
# and the bench check the library against; never part of it.
$(BUILD)/test_core: tests/c/test_core.c ref/alg1.c ref/alg1.h sim/sim.h $(SIM_LIB)
	$(CC) $(SIM_CPPFLAGS) -Iref $(WARN_TEST) $(CFLAGS) tests/c/test_core.c ref/alg1.c \
	    $(SIM_LIB) -lm -o $@

$(BUILD)/test_frame: tests/c/test_frame.c sim/sim.h $(SIM_LIB)
	$(CC) $(SIM_CPPFLAGS) $(WARN_TEST) $(CFLAGS) $< $(SIM_LIB) -lm -o $@

$(BUILD)/test_sim: tests/c/test_sim.c tests/c/check.h sim/sim.h $(SIM_LIB)
	$(CC) $(SIM_CPPFLAGS) $(WARN_TEST) $(CFLAGS) $< $(SIM_LIB) -lm -o $@

$(BUILD)/test_safety: tests/c/test_safety.c tests/c/check.h $(BUILD)/libsonarmap.a
	$(CC) $(CPPFLAGS) $(WARN_TEST) $(CFLAGS) $< $(BUILD)/libsonarmap.a -lm -o $@

$(BUILD)/example_minimal: examples/minimal.c $(BUILD)/libsonarmap.a
	$(CC) $(CPPFLAGS) $(WARN) $(CFLAGS) $< $(BUILD)/libsonarmap.a -lm -o $@

test-c: $(C_TESTS) $(BUILD)/libsonarmap.so ## run the C tests
	@for t in $(C_TESTS); do echo "== $$t"; $$t || exit 1; done
	@echo "$(words $(C_TESTS)) C test programs passed" > $(BUILD)/test-c.txt

$(VENV)/bin/python:
	$(PYTHON) -m venv $(VENV)
	$(VPY) -m pip install -q --upgrade pip
	$(VPY) -m pip install -q -r python/requirements-dev.txt

# Reinstall the bindings whenever the C core or the package changes.
$(STAMP): $(VENV)/bin/python $(LIB_SRC) $(LIB_HDR) $(PY_SRC)
	rm -rf $(BUILD)/python python/*.egg-info
	$(VPY) -m pip install -q --no-build-isolation .
	$(VPY) -c "import sonarbridge"
	@touch $@

venv: $(STAMP) ## create .venv with sonarbridge and the test tools

test-py: lib $(STAMP) ## run pytest
	$(VPY) -m pytest -q tests/python --junitxml=$(BUILD)/pytest.xml

# The recipe runs after every prerequisite, the MCU checks included (mk/mcu.mk
# adds them): the totals are the last lines, and only a passing run gets here.
test: all test-c test-py ## build everything and run every test; the totals last
	@$(PYTHON) mk/summary.py $(BUILD) $(if $(shell command -v $(MCU_CC) 2>/dev/null),mcu,no-mcu)

# ---- install ---------------------------------------------------------------
# make install PREFIX=$$HOME/.local: the header, both libraries and sonarmap.pc,
# so that  cc app.c $$(pkg-config --cflags --libs sonarmap)  links.

PREFIX     ?= /usr/local
DESTDIR    ?=
INCLUDEDIR ?= $(PREFIX)/include
LIBDIR     ?= $(PREFIX)/lib
PCDIR      ?= $(LIBDIR)/pkgconfig
SM_VERSION = $(shell sed -n 's/^\#define SM_VERSION_MAJOR \([0-9]*\)/\1/p' include/sonarmap.h).$(shell \
             sed -n 's/^\#define SM_VERSION_MINOR \([0-9]*\)/\1/p' include/sonarmap.h)

install: lib ## install header, libraries and sonarmap.pc under PREFIX (/usr/local)
	install -d $(DESTDIR)$(INCLUDEDIR) $(DESTDIR)$(LIBDIR) $(DESTDIR)$(PCDIR)
	install -m 644 include/sonarmap.h $(DESTDIR)$(INCLUDEDIR)/
	install -m 644 $(BUILD)/libsonarmap.a $(DESTDIR)$(LIBDIR)/
	install -m 755 $(BUILD)/libsonarmap.so $(DESTDIR)$(LIBDIR)/
	printf '%s\n' 'prefix=$(PREFIX)' 'includedir=$(INCLUDEDIR)' 'libdir=$(LIBDIR)' '' \
	    'Name: sonarmap' 'Description: sonar occupancy-grid mapping (forward sensor model), C99, no heap' \
	    'Version: $(SM_VERSION)' 'Cflags: -I$${includedir}' 'Libs: -L$${libdir} -lsonarmap' \
	    'Libs.private: -lm' > $(DESTDIR)$(PCDIR)/sonarmap.pc

uninstall: ## remove what make install put under PREFIX
	rm -f $(DESTDIR)$(INCLUDEDIR)/sonarmap.h $(DESTDIR)$(LIBDIR)/libsonarmap.a \
	    $(DESTDIR)$(LIBDIR)/libsonarmap.so $(DESTDIR)$(PCDIR)/sonarmap.pc

# ---- demo ------------------------------------------------------------------

demo: all $(STAMP) ## firmware_sim on a pty -> pyserial -> mapper: writes map.pgm/.yaml/.png
	$(VPY) -m sonarbridge --simulate -v --out map.pgm --stats-json map_stats.json

# ---- Cortex-M4F: make mcu, mcu-report, mcu-test ----------------------------

include mk/mcu.mk

# ---- misc ------------------------------------------------------------------

help: ## list the targets
	@grep -hE '^[a-zA-Z_-]+:.*## ' $(MAKEFILE_LIST) | \
	    awk -F':.*## ' '{printf "  %-12s %s\n", $$1, $$2}'

clean: ## remove build outputs (keeps .venv)
	rm -rf $(BUILD) python/*.egg-info

# ---- soak: 10^6 frames with faults through the bridge (outside make test) --

soak: all $(STAMP) ## 1e6 faulty frames through the bridge: RSS flat, counters exact, no fd leaked
	$(VPY) tests/soak.py

include mk/bench.mk
include mk/fuzz.mk
include mk/sanitize.mk
include mk/lint.mk
