# Benchmarks (issue 5): build/bench times whole frames; build/bench_frame is
# the fixed frame whose instruction count tests/python/test_instructions.py
# guards. Included from the Makefile.

BENCH_CFLAGS = $(SIM_CPPFLAGS) -Iref -Ibench $(WARN_TEST) $(CFLAGS)
BENCH_SRC    = bench/bench.c bench/world.c bench/alg1_map.c ref/alg1.c
BENCH_HDR    = bench/world.h bench/alg1_map.h ref/alg1.h sim/sim.h include/sonarmap.h

.PHONY: bench bench-py bench-callgrind

$(BUILD)/bench: $(BENCH_SRC) $(BENCH_HDR) $(SIM_LIB)
	$(CC) $(BENCH_CFLAGS) $(BENCH_SRC) $(SIM_LIB) -lm -o $@

bench: $(BUILD)/bench ## time whole frames, one JSON line per case
	$(BUILD)/bench

$(BUILD)/bench_frame: bench/frame.c include/sonarmap.h $(BUILD)/libsonarmap.a
	$(CC) $(CPPFLAGS) $(WARN_TEST) $(CFLAGS) $< $(BUILD)/libsonarmap.a -lm -o $@

# pytest's instruction-count test needs the fixed-frame binary.
test-py: $(BUILD)/bench_frame

bench-py: $(BUILD)/bench $(STAMP) ## Mapper.update from Python against C, per frame
	$(VPY) bench/python_overhead.py

# Instructions per frame of each case (callgrind counts the mapper only;
# Algorithm 1 on three frames of a fresh map: its O(N^2) cost hardly
# depends on the map).
BENCH_CG_FRAMES ?= 100
bench-callgrind: $(BUILD)/bench ## instructions per frame of each bench case
	@for c in fm_z3 ism_z3 alg1_z3 fm_z1.5 fm_z6; do \
	    w=200; f=$(BENCH_CG_FRAMES); [ $$c = alg1_z3 ] && w=0 && f=3; \
	    valgrind --tool=callgrind --callgrind-out-file=$(BUILD)/callgrind.$$c \
	        --toggle-collect=sm_mapper_update --toggle-collect=alg1_map_frame \
	        $(BUILD)/bench --case $$c --warmup $$w --frames $$f >/dev/null 2>&1 || exit 1; \
	    awk -v c=$$c -v n=$$((w + f)) '/^summary:/ { printf "{\"case\": \"%s\", \"instructions_per_frame\": %d}\n", c, $$2 / n }' \
	        $(BUILD)/callgrind.$$c; \
	done
