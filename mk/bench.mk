# Benchmarks (issue 5): build/bench times whole frames; build/bench_frame is
# the fixed frame whose instruction count tests/python/test_instructions.py
# guards. Included from the Makefile.

BENCH_CFLAGS = $(CPPFLAGS) -Itests/c -Ibench $(WARN_TEST) $(CFLAGS)
BENCH_SRC    = bench/bench.c bench/world.c bench/alg1_map.c tests/c/alg1.c
BENCH_HDR    = bench/world.h bench/alg1_map.h tests/c/alg1.h include/sonarmap.h

.PHONY: bench bench-py bench-callgrind

$(BUILD)/bench: $(BENCH_SRC) $(BENCH_HDR) $(BUILD)/libsonarmap.a
	$(CC) $(BENCH_CFLAGS) $(BENCH_SRC) $(BUILD)/libsonarmap.a -lm -o $@

bench: $(BUILD)/bench ## time whole frames, one JSON line per case
	$(BUILD)/bench
