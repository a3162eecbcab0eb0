# make sanitize (issue 12): the C tests, the fuzzers' saved inputs and the
# cffi extension built with ASan + UBSan (every check fatal, float->int
# overflow included), run, and pytest run on that extension; then make
# memcheck: the C tests under valgrind, 0 errors. Neither touches the
# normal build: the C side builds in $(SAN_BUILD), the extension is
# installed into $(SAN_PY) and put first on PYTHONPATH for .venv's python.

SAN_CC    ?= gcc
SAN_BUILD ?= $(BUILD)/san
SAN_PY     = $(SAN_BUILD)/py
SAN_FLAGS  = -fsanitize=address,undefined,float-cast-overflow -fno-sanitize-recover=all \
             -fno-omit-frame-pointer
SAN_CFLAGS = -O1 -g $(SAN_FLAGS)
# CPython keeps its arenas to the end: leak reports there are noise, not ours.
SAN_PY_ENV = ASAN_OPTIONS=detect_leaks=0:abort_on_error=1 \
             UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
             LD_PRELOAD=$$($(SAN_CC) -print-file-name=libasan.so) PYTHONPATH=$(SAN_PY)
# Instruction counts under a sanitizer mean nothing, and callgrind cannot
# run a process with libasan preloaded.
# Left out: callgrind cannot run under a preloaded libasan; the packaging
# and README tests build packages and C programs in subprocesses that would
# inherit the preload, and exercise no code the other tests do not; the
# view tests import matplotlib, whose own extensions abort under the preload
# (in font_manager's import, before any of our code runs).
SAN_PYTEST_SKIP = --ignore=tests/python/test_instructions.py \
                  --ignore=tests/python/test_packaging.py --ignore=tests/python/test_readme.py \
                  --ignore=tests/python/test_view.py

.PHONY: sanitize sanitize-c sanitize-py memcheck

sanitize-c: ## C tests and fuzz replays under ASan + UBSan
	$(MAKE) BUILD=$(SAN_BUILD) CC=$(SAN_CC) CFLAGS="$(SAN_CFLAGS)" \
	    ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1 test-c

# The extension: pip into a folder of its own, with the sanitizer flags
# (setuptools adds CFLAGS and LDFLAGS to its compile and link lines).
$(SAN_PY)/.stamp: $(STAMP) $(LIB_SRC) $(LIB_HDR) $(PY_SRC)
	rm -rf $(SAN_PY) build/python *.egg-info python/*.egg-info
	CFLAGS="$(SAN_CFLAGS)" LDFLAGS="$(SAN_FLAGS)" $(VPY) -m pip install -q \
	    --no-build-isolation --no-deps --target $(SAN_PY) .
	rm -rf build/python *.egg-info python/*.egg-info
	$(SAN_PY_ENV) $(VPY) -c "import sonarbridge, sys; \
	    assert sonarbridge.__file__.startswith('$(abspath $(SAN_PY))'), sonarbridge.__file__"
	@touch $@

sanitize-py: all $(BUILD)/bench_frame $(SAN_PY)/.stamp ## pytest on the ASan + UBSan extension
	$(SAN_PY_ENV) $(VPY) -m pytest -q -p no:cacheprovider $(SAN_PYTEST_SKIP) tests/python

sanitize: sanitize-c sanitize-py ## ASan + UBSan: C tests, fuzz replays, pytest

# valgrind memcheck on the plain -O2 build of every C test (the fuzz
# replays included): any error, or a leak, fails.
memcheck: $(C_TESTS) fuzz-replay ## the C tests under valgrind memcheck, 0 errors
	@for t in $(C_TESTS); do echo "== memcheck $$t"; \
	    valgrind -q --error-exitcode=1 --leak-check=full --errors-for-leak-kinds=all \
	        $$t >/dev/null || exit 1; done
	@for h in $(FUZZ_ALL); do echo "== memcheck replay_$$h"; \
	    valgrind -q --error-exitcode=1 --leak-check=full --errors-for-leak-kinds=all \
	        $(BUILD)/replay_$$h tests/fuzz/corpus/$$h $$(ls -d tests/fuzz/regress/$$h 2>/dev/null) \
	        >/dev/null || exit 1; done
