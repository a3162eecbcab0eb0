# Cortex-M4F cross build, budgets and the qemu test (issue 6).
# make mcu          the library and examples/firmware for the M4F, a size
#                   table, and the checks: no heap, no double, code budgets
#                   (the mapper as linked into build/mcu/mapper.elf <= 8 KiB,
#                   the full library summed <= 10240 B: mcu/budget.py)
# make mcu-report   stack worst cases, workspace formula, firmware flash/RAM
# make mcu-test     the shared scenario on qemu mps2-an386 against the host
# Every tool can be overridden: make mcu MCU_CC=/opt/gcc-arm/bin/arm-none-eabi-gcc

MCU_PREFIX  ?= arm-none-eabi-
MCU_CC      ?= $(MCU_PREFIX)gcc
MCU_SIZE    ?= $(MCU_PREFIX)size
MCU_NM      ?= $(MCU_PREFIX)nm
MCU_OBJDUMP ?= $(MCU_PREFIX)objdump
MCU_AR      ?= $(MCU_PREFIX)ar
QEMU_ARM    ?= qemu-system-arm
QEMU_TIMEOUT ?= 600
MCU_BUILD   ?= $(BUILD)/mcu

MCU_ARCH    = -mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard
MCU_CFLAGS ?= -Os
# A 90 degree, 3 m cone at 0.1 m has at most 785 cells (sm_cone_cells_bound):
# 1024 keeps the workspace at 38 KiB instead of 146 KiB. The host half of
# mcu-test is built with the same limits.
MCU_LIMITS ?= -DSM_MAX_CONE_CELLS=1024
MCU_ALL_CFLAGS = $(MCU_ARCH) $(MCU_CFLAGS) -ffunction-sections -fdata-sections \
                 $(WARN) $(MCU_LIMITS)
# Frame sizes (.su) and call graphs (.ci) beside each library object.
MCU_SU      = -fstack-usage -fcallgraph-info=su
MCU_LDFLAGS = $(MCU_ARCH) -nostartfiles --specs=nano.specs -T mcu/mps2_an386.ld \
              -Wl,--gc-sections
MCU_LIBS    = -lm -lc -lgcc

MCU_OBJ     = $(LIB_SRC:src/%.c=$(MCU_BUILD)/obj/%.o)
# The full library's size (every feature a host build has): everything but
# the frame codec (firmware may link it alone), the status strings both
# share (linked only if sm_strerror is called) and the one-cone API of
# fm_cone.c (sm_fm_cone_*, for tests and hosts: budget.py checks that the
# firmware image links none of it). The mapper's flash budget itself is
# counted in the budget image below, as linked.
MCU_UNLINKED   = fm_cone.o
MCU_MAPPER_OBJ = $(filter-out $(addprefix $(MCU_BUILD)/obj/,frame.o status.o $(MCU_UNLINKED)),$(MCU_OBJ))
# Features a firmware links only if it calls them, reported beside the
# budget: the rolling window, the frame codec, the inverse model, the
# one-cone API and the status strings.
MCU_BESIDE  = $(addprefix $(MCU_BUILD)/obj/,window.o frame.o ism.o fm_cone.o status.o)
MCU_PLAT_HDR = mcu/platform.h
# The budget image (mcu/mapper_image.c): the mapper's API and nothing else,
# on the library built without the inverse model (SM_NO_ISM: a firmware
# that maps with the forward model has no use for the baseline).
MCU_MAPPER_ELF = $(MCU_BUILD)/mapper.elf
MCU_NO_ISM_OBJ = $(LIB_SRC:src/%.c=$(MCU_BUILD)/obj_no_ism/%.o)
MCU_IMAGES  = $(MCU_BUILD)/firmware.elf $(MCU_BUILD)/scenario.elf $(MCU_MAPPER_ELF)
MCU_SIZES   = $(MCU_BUILD)/sizes.o $(MCU_BUILD)/sizes_default.o

.PHONY: mcu mcu-report mcu-test mcu-toolchain

$(MCU_BUILD)/obj/%.o: src/%.c $(LIB_HDR)
	@mkdir -p $(dir $@)
	$(MCU_CC) $(CPPFLAGS) $(MCU_ALL_CFLAGS) $(MCU_SU) -c $< -o $@

$(MCU_BUILD)/obj_no_ism/%.o: src/%.c $(LIB_HDR)
	@mkdir -p $(dir $@)
	$(MCU_CC) $(CPPFLAGS) $(MCU_ALL_CFLAGS) $(MCU_SU) -DSM_NO_ISM -c $< -o $@

$(MCU_BUILD)/libsonarmap_no_ism.a: $(MCU_NO_ISM_OBJ)
	$(MCU_AR) rcs $@ $^

$(MCU_BUILD)/mcu/%.o: mcu/%.c $(MCU_PLAT_HDR) include/sonarmap.h
	@mkdir -p $(dir $@)
	$(MCU_CC) $(CPPFLAGS) -Imcu $(MCU_ALL_CFLAGS) -c $< -o $@

$(MCU_BUILD)/libsonarmap.a: $(MCU_OBJ)
	$(MCU_AR) rcs $@ $^

$(MCU_BUILD)/sizes.o: mcu/sizes.c $(LIB_HDR)
	@mkdir -p $(dir $@)
	$(MCU_CC) $(CPPFLAGS) -Isrc $(MCU_ARCH) $(WARN) $(MCU_LIMITS) -c $< -o $@

$(MCU_BUILD)/sizes_default.o: mcu/sizes.c $(LIB_HDR)
	@mkdir -p $(dir $@)
	$(MCU_CC) $(CPPFLAGS) -Isrc $(MCU_ARCH) $(WARN) -c $< -o $@

$(MCU_BUILD)/firmware.elf: examples/firmware/main.c $(MCU_BUILD)/mcu/startup.o \
        $(MCU_BUILD)/mcu/uart.o $(MCU_BUILD)/libsonarmap.a mcu/mps2_an386.ld
	$(MCU_CC) $(CPPFLAGS) -Imcu $(MCU_ALL_CFLAGS) $(MCU_LDFLAGS) \
	    -Wl,-Map,$(MCU_BUILD)/firmware.map -o $@ $< $(MCU_BUILD)/mcu/startup.o \
	    $(MCU_BUILD)/mcu/uart.o $(MCU_BUILD)/libsonarmap.a $(MCU_LIBS)

$(MCU_MAPPER_ELF): mcu/mapper_image.c $(MCU_BUILD)/mcu/startup.o \
        $(MCU_BUILD)/mcu/uart.o $(MCU_BUILD)/libsonarmap_no_ism.a mcu/mps2_an386.ld
	$(MCU_CC) $(CPPFLAGS) -Imcu $(MCU_ALL_CFLAGS) $(MCU_LDFLAGS) \
	    -Wl,-Map,$(MCU_BUILD)/mapper.map -o $@ $< $(MCU_BUILD)/mcu/startup.o \
	    $(MCU_BUILD)/mcu/uart.o $(MCU_BUILD)/libsonarmap_no_ism.a $(MCU_LIBS)

$(MCU_BUILD)/scenario.elf: tests/mcu/scenario.c sim/rng.c sim/sim.h $(MCU_BUILD)/mcu/startup.o \
        $(MCU_BUILD)/mcu/semihost.o $(MCU_BUILD)/libsonarmap.a mcu/mps2_an386.ld
	$(MCU_CC) $(CPPFLAGS) -Imcu -Isim $(MCU_ALL_CFLAGS) $(MCU_LDFLAGS) \
	    -Wl,-Map,$(MCU_BUILD)/scenario.map -o $@ $< sim/rng.c $(MCU_BUILD)/mcu/startup.o \
	    $(MCU_BUILD)/mcu/semihost.o $(MCU_BUILD)/libsonarmap.a $(MCU_LIBS)

mcu-toolchain:
	@command -v $(MCU_CC) >/dev/null || { echo "$(MCU_CC) not found" \
	    "(Debian: apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi)"; exit 1; }

mcu: mcu-toolchain $(MCU_BUILD)/libsonarmap.a $(MCU_IMAGES) ## cross-build for Cortex-M4F, check heap/double/size
	@echo "== arm-none-eabi-size (library objects, then the linked images)"
	@$(MCU_SIZE) $(MCU_OBJ) $(MCU_IMAGES)
	@$(PYTHON) mcu/budget.py check --nm $(MCU_NM) --size $(MCU_SIZE) \
	    --objects $(MCU_OBJ) $(MCU_NO_ISM_OBJ) --mapper $(MCU_MAPPER_OBJ) --images $(MCU_IMAGES) \
	    --link-map $(MCU_BUILD)/firmware.map --unlinked $(MCU_UNLINKED) \
	    --budget-map $(MCU_BUILD)/mapper.map --beside $(MCU_BESIDE)

mcu-report: mcu $(MCU_SIZES) ## stack worst cases, workspace formula, flash and RAM
	@$(PYTHON) mcu/budget.py report --nm $(MCU_NM) --size $(MCU_SIZE) \
	    --objdump $(MCU_OBJDUMP) --ci $(MCU_OBJ:.o=.ci) --ci-budget $(MCU_NO_ISM_OBJ:.o=.ci) \
	    --images $(MCU_IMAGES) \
	    --sizes $(MCU_SIZES) --firmware $(MCU_BUILD)/firmware.elf

# The host half: the same scenario and library sources, the same limits.
$(MCU_BUILD)/scenario_host: tests/mcu/scenario.c sim/rng.c sim/sim.h mcu/host.c $(LIB_SRC) $(LIB_HDR) $(MCU_PLAT_HDR)
	@mkdir -p $(dir $@)
	$(CC) $(CPPFLAGS) -Imcu -Isim $(WARN) $(CFLAGS) $(MCU_LIMITS) tests/mcu/scenario.c sim/rng.c \
	    mcu/host.c $(LIB_SRC) -lm -o $@

$(MCU_BUILD)/scenario.host.txt: $(MCU_BUILD)/scenario_host
	$< > $@

$(MCU_BUILD)/scenario.qemu.txt: $(MCU_BUILD)/scenario.elf
	@command -v $(QEMU_ARM) >/dev/null || { echo "$(QEMU_ARM) not found" \
	    "(Debian: apt-get install qemu-system-arm)"; exit 1; }
	rm -f $@.tmp
	timeout $(QEMU_TIMEOUT) $(QEMU_ARM) -M mps2-an386 -nographic -monitor none -serial none \
	    -chardev file,id=semihosting,path=$@.tmp \
	    -semihosting-config enable=on,target=native,chardev=semihosting -kernel $<
	mv $@.tmp $@

mcu-test: mcu $(MCU_BUILD)/scenario.host.txt $(MCU_BUILD)/scenario.qemu.txt ## run the scenario under qemu and compare with the host
	$(PYTHON) tests/mcu/compare.py $(MCU_BUILD)/scenario.host.txt $(MCU_BUILD)/scenario.qemu.txt

# ---- hooks into make test ----------------------------------------------

$(BUILD)/test_window: tests/c/test_window.c sim/sim.h $(SIM_LIB)
	$(CC) $(SIM_CPPFLAGS) $(WARN_TEST) $(CFLAGS) $< $(SIM_LIB) -lm -o $@

C_TESTS += $(BUILD)/test_window
test-c: $(BUILD)/test_window

# The budget image's SM_NO_ISM build refuses the inverse model and maps the
# forward model exactly as the full library does (tests/c/test_no_ism.c).
NO_ISM_DEPS = tests/c/test_no_ism.c sim/rng.c sim/sim.h $(LIB_SRC) $(LIB_HDR)
$(BUILD)/test_no_ism: $(NO_ISM_DEPS)
	@mkdir -p $(dir $@)
	$(CC) $(SIM_CPPFLAGS) -DSM_NO_ISM $(WARN) $(CFLAGS) $< sim/rng.c $(LIB_SRC) -lm -o $@
$(BUILD)/test_no_ism_full: $(NO_ISM_DEPS)
	$(CC) $(SIM_CPPFLAGS) $(WARN) $(CFLAGS) $< sim/rng.c $(LIB_SRC) -lm -o $@

.PHONY: test-no-ism
test-no-ism: $(BUILD)/test_no_ism $(BUILD)/test_no_ism_full
	$(BUILD)/test_no_ism > $(BUILD)/test_no_ism.txt
	$(BUILD)/test_no_ism_full > $(BUILD)/test_no_ism_full.txt
	cmp $(BUILD)/test_no_ism.txt $(BUILD)/test_no_ism_full.txt
	@echo "SM_NO_ISM: ISM refused, forward-model maps identical ($$(wc -l < $(BUILD)/test_no_ism.txt) configurations)"
test-c: test-no-ism

# The MCU checks run with make test wherever the cross compiler is
# installed; in CI (CI=true) a missing toolchain is an error, not a skip.
ifneq ($(shell command -v $(MCU_CC) 2>/dev/null),)
test: mcu-report mcu-test
else ifeq ($(CI),true)
test: mcu-toolchain
else
test: mcu-skipped
.PHONY: mcu-skipped
mcu-skipped:
	@echo "NOTE: $(MCU_CC) not found: MCU checks skipped (CI=true makes this an error)"
endif
