# Coverage-guided fuzzing (issue 12): libFuzzer harnesses in tests/fuzz/,
# built by clang with ASan + UBSan, and their saved inputs replayed by
# `make test` with the ordinary compiler. docs/hardening.md says how to
# add a harness (C or, with atheris, Python).
#
# make fuzz FUZZ_SECONDS=60     every harness, one after another, N seconds each
# make fuzz FUZZ_HARNESSES=decoder FUZZ_SECONDS=180
#
# New inputs go to $(BUILD)/fuzz/corpus/<harness> (the committed seeds in
# tests/fuzz/corpus/<harness> are read, never written); a crash is saved as
# $(BUILD)/fuzz/crash-<harness>-<sha1> and fails the target.

FUZZ_CC      ?= clang
FUZZ_SECONDS ?= 30
FUZZ_HARNESSES ?= $(FUZZ_ALL)
FUZZ_ARGS    ?=
FUZZ_BUILD    = $(BUILD)/fuzz
FUZZ_SAN      = -fsanitize=address,undefined,float-cast-overflow -fno-sanitize-recover=all
FUZZ_CFLAGS   = -g -O2 -std=c99 -D_POSIX_C_SOURCE=200809L $(FUZZ_SAN) $(SIM_CPPFLAGS) -Itests/fuzz
FUZZ_HDR      = tests/fuzz/fuzz.h tests/fuzz/ref_frame.h
FUZZ_ALL      = decoder frame rig window update rigfile rosmap
# Sources a harness needs beyond the library and sim/ (firmware_sim's
# reader), built into both its fuzzer and its replay.
FUZZ_SRC_rigfile = firmware_sim/rigfile.c
FUZZ_DEP_rigfile = firmware_sim/rigfile.c firmware_sim/fwsim.h
FUZZ_INC_rigfile = -Ifirmware_sim
# Per-harness libFuzzer options. Streams past 512 bytes add no decoder
# state (a frame is at most 96 bytes) and cost executions.
FUZZ_OPTS_decoder = -max_len=512

# Python harnesses (atheris; docs/hardening.md): tests/fuzz/py/fuzz_<name>.py
# for each <name> here, seeds in tests/fuzz/corpus/<name>/ (tests/fuzz/py/README).
PY_FUZZ_ALL  ?= native arcos mavlink importers rigtoml logmeta rigagree
PY_FUZZ_HARNESSES ?= $(PY_FUZZ_ALL)

.PHONY: fuzz fuzz-build fuzz-replay

# sim/ for its generator (the decoder harness chunks its stream with it).
.SECONDEXPANSION:
$(FUZZ_BUILD)/fuzz_%: tests/fuzz/fuzz_%.c $(FUZZ_HDR) $(LIB_SRC) $(LIB_HDR) $(SIM_SRC) sim/sim.h \
                      $$(FUZZ_DEP_$$*)
	@mkdir -p $(dir $@)
	$(FUZZ_CC) $(FUZZ_CFLAGS) $(FUZZ_INC_$*) -fsanitize=fuzzer $< $(FUZZ_SRC_$*) $(LIB_SRC) \
	    $(SIM_SRC) -lm -o $@

fuzz-build: $(FUZZ_HARNESSES:%=$(FUZZ_BUILD)/fuzz_%)

# One harness at a time: the machine's cores are shared.
# rigagree runs build/firmware_sim on each input (the C rig reader beside the bridge's).
fuzz: fuzz-build $(BUILD)/firmware_sim ## run each libFuzzer harness FUZZ_SECONDS seconds (clang)
	@set -e; $(foreach h,$(FUZZ_HARNESSES), \
	    mkdir -p $(FUZZ_BUILD)/corpus/$(h); \
	    echo "== fuzz_$(h), $(FUZZ_SECONDS) s"; \
	    $(FUZZ_BUILD)/fuzz_$(h) -max_total_time=$(FUZZ_SECONDS) -print_final_stats=1 \
	        -timeout=10 -rss_limit_mb=2048 -artifact_prefix=$(FUZZ_BUILD)/crash-$(h)- \
	        $(FUZZ_OPTS_$(h)) $(FUZZ_ARGS) $(FUZZ_BUILD)/corpus/$(h) tests/fuzz/corpus/$(h);)
	@set -e; $(foreach p,$(PY_FUZZ_HARNESSES), \
	    mkdir -p $(FUZZ_BUILD)/corpus/$(p); \
	    echo "== tests/fuzz/py/fuzz_$(p).py (atheris), $(FUZZ_SECONDS) s"; \
	    $(VPY) tests/fuzz/py/fuzz_$(p).py -max_total_time=$(FUZZ_SECONDS) -print_final_stats=1 \
	        -timeout=10 -artifact_prefix=$(FUZZ_BUILD)/crash-$(p)- $(FUZZ_OPTS_$(p)) \
	        $(FUZZ_ARGS) $(FUZZ_BUILD)/corpus/$(p) tests/fuzz/corpus/$(p);)

# The same harnesses on a plain main(): every committed seed and
# regression input, with $(CC) and $(CFLAGS) (so under make sanitize too).
$(BUILD)/replay_%: tests/fuzz/fuzz_%.c tests/fuzz/replay.c $(FUZZ_HDR) sim/sim.h $(SIM_LIB) \
                   $$(FUZZ_DEP_$$*)
	$(CC) $(SIM_CPPFLAGS) -Itests/fuzz $(FUZZ_INC_$*) $(WARN_TEST) -D_POSIX_C_SOURCE=200809L \
	    $(CFLAGS) $< tests/fuzz/replay.c $(FUZZ_SRC_$*) $(SIM_LIB) -lm -o $@

fuzz-replay: $(FUZZ_ALL:%=$(BUILD)/replay_%) $(if $(PY_FUZZ_ALL),$(STAMP) $(BUILD)/firmware_sim) ## replay the fuzzers' committed inputs
	@for h in $(FUZZ_ALL); do \
	    $(BUILD)/replay_$$h tests/fuzz/corpus/$$h $$(ls -d tests/fuzz/regress/$$h 2>/dev/null) \
	        || exit 1; \
	done
	@set -e; $(foreach p,$(PY_FUZZ_ALL), \
	    $(VPY) tests/fuzz/py/fuzz_$(p).py -runs=0 tests/fuzz/corpus/$(p) \
	        $$(ls -d tests/fuzz/regress/$(p) 2>/dev/null);)

test-c: fuzz-replay

# What the fuzzers found, as C tests (tests/c/test_hardening.c).
$(BUILD)/test_hardening: tests/c/test_hardening.c tests/c/check.h $(BUILD)/libsonarmap.a
	$(CC) $(CPPFLAGS) -Itests/c $(WARN_TEST) $(CFLAGS) $< $(BUILD)/libsonarmap.a -lm -o $@

C_TESTS += $(BUILD)/test_hardening
test-c: $(BUILD)/test_hardening
