# ECU firmware build.
#
#   make host           build/host/libaseha_fw.so   host shared library for SIL (cffi)
#   make test           C tests under ASan + UBSan (tests/test_*.c, each linked with all objects
#                       and the test-only reference library tests/fx_ref.c)
#   make ref            build/host/libfx_ref.so          the reference library (tests/fx_ref.c)
#                       with the firmware, for tests/test_fixmath_c.py (cffi)
#   make m4             build/m4/libaseha_fw.a       Cortex-M4 static library (soft float)
#   make check-nofloat  fail if floating point can reach the M4 firmware (see below)
#   make size           arm-none-eabi-size of the M4 objects and of the gc-linked image
#   make misra          cppcheck + MISRA C:2012 addon on src/ (see MISRA.md)
#   make format         clang-format -i on src/, tests/ and host/ (.clang-format; not the generated
#                       generated/ and src/aseha_config_default.c)
#   make format-check   fail if clang-format would change a file of src/ or tests/
#   make clean
#
# Every src/*.c and generated/*.c (the cantools CAN codec) is picked up automatically; host/*.c
# (helpers of the virtual bench, not firmware) go into the host library only.
# Objects go to build/<kind>/obj/<dir>/<name>.o.
#
# check-nofloat fails if
#   1. the keyword float or double appears in the code of src/ (comments stripped first);
#   2. any src/ object defines or references a floating-point helper symbol;
#   3. the image linked from all objects with --gc-sections (roots: every global symbol defined
#      in src/, libgcc linked) contains one.  This is how the generated codec's unused
#      *_is_in_phys_range(double) functions are allowed in the library but not in an image.
# NOFLOAT_OBJS=... and MISRA_SRC=... point steps 2 / misra at other inputs (used by
# tests/test_fixmath_c.py to show that both checks do fail on bad input).

SRC_DIR   := src
GEN_DIR   := generated
HOST_SRC_DIR := host
TEST_DIR  := tests
BUILD     := build
SRCS      := $(sort $(wildcard $(SRC_DIR)/*.c))
GEN_SRCS  := $(sort $(wildcard $(GEN_DIR)/*.c))
HDRS      := $(sort $(wildcard $(SRC_DIR)/*.h $(GEN_DIR)/*.h $(HOST_SRC_DIR)/*.h))
HOST_ONLY_SRCS := $(sort $(wildcard $(HOST_SRC_DIR)/*.c))
TESTS     := $(sort $(wildcard $(TEST_DIR)/test_*.c))
# test-only sources linked into every test (exact reference functions, not firmware)
TEST_LIBS := $(TEST_DIR)/fx_ref.c
ALL_SRCS  := $(SRCS) $(GEN_SRCS)

WARN      := -std=c99 -Wall -Wextra -Werror -pedantic -Wconversion -Wsign-conversion
CPPFLAGS  := -I$(SRC_DIR) -I$(GEN_DIR)

# Host (SIL) shared library.
CC        ?= cc
HOST_DIR  := $(BUILD)/host
HOST_OBJS := $(patsubst %.c,$(HOST_DIR)/obj/%.o,$(ALL_SRCS) $(HOST_ONLY_SRCS))
HOST_LIB  := $(HOST_DIR)/libaseha_fw.so
REF_LIB   := $(HOST_DIR)/libfx_ref.so
HOST_CFLAGS := $(WARN) -O2 -g -fPIC

# Sanitizer tests.
SAN       := -fsanitize=undefined,address -fno-sanitize-recover=all
TEST_BLD  := $(BUILD)/test
TEST_OBJS := $(patsubst %.c,$(TEST_BLD)/obj/%.o,$(ALL_SRCS) $(TEST_LIBS))
TEST_BINS := $(patsubst $(TEST_DIR)/%.c,$(TEST_BLD)/%,$(TESTS))
TEST_CFLAGS := $(WARN) -O1 -g -fno-omit-frame-pointer $(SAN)

# Cortex-M4 (PIL) static library.
ARM_PREFIX ?= arm-none-eabi-
ARM_CC    := $(ARM_PREFIX)gcc
ARM_AR    := $(ARM_PREFIX)ar
ARM_NM    := $(ARM_PREFIX)nm
ARM_SIZE  := $(ARM_PREFIX)size
M4_DIR    := $(BUILD)/m4
M4_ARCH   := -mcpu=cortex-m4 -mthumb -mfloat-abi=soft
M4_CFLAGS := $(WARN) $(M4_ARCH) -Os -ffunction-sections -fdata-sections
M4_SRC_OBJS := $(patsubst %.c,$(M4_DIR)/obj/%.o,$(SRCS))
M4_OBJS   := $(patsubst %.c,$(M4_DIR)/obj/%.o,$(ALL_SRCS))
M4_LIB    := $(M4_DIR)/libaseha_fw.a
M4_GC_ELF := $(M4_DIR)/gc_check.elf

# Objects inspected by check-nofloat step 2 (overridable).
NOFLOAT_OBJS ?= $(M4_SRC_OBJS)
# Soft-float / FP helper symbols of libgcc and the ARM EABI: __aeabi_f*, __aeabi_d*,
# __aeabi_*2f / __aeabi_*2d conversions, and every __*sf* / __*df* routine (__adddf3,
# __muldf3, __addsf3, __floatsidf, __extendsfdf2, __fixdfsi, ...).
FLOAT_SYMS := (__aeabi_[fd]|__aeabi_[a-z0-9]*2[fd]([^a-z0-9]|$$)|__adddf3|__muldf3|__[a-z0-9_]*(sf|df))

# MISRA C:2012 through cppcheck's addon (generated/ is on the include path so that types and
# macros resolve; findings inside generated files are suppressed, see MISRA.md).
CPPCHECK  ?= cppcheck
MISRA_SUPP := misra_suppressions.txt
MISRA_SRC ?= $(SRC_DIR)
MISRA_FLAGS := --addon=misra --enable=warning,style,portability --std=c99 --error-exitcode=1 \
               --inline-suppr --suppressions-list=$(MISRA_SUPP) --platform=unix32 \
               -I$(SRC_DIR) -I$(GEN_DIR) --suppress='*:$(GEN_DIR)/*' \
               --suppress=missingIncludeSystem --quiet

.PHONY: all host ref test m4 check-nofloat size misra format format-check clean

# Keep the objects that are only reached through pattern rules (no re-compile every run).
.SECONDARY:

all: host

# ---- host ---------------------------------------------------------------------------------
host: $(HOST_LIB)

$(HOST_LIB): $(HOST_OBJS)
	$(CC) -shared -o $@ $^ -lm

ref: $(REF_LIB)

$(REF_LIB): $(HOST_OBJS) $(HOST_DIR)/obj/$(TEST_DIR)/fx_ref.o
	$(CC) -shared -o $@ $^ -lm

$(HOST_DIR)/obj/$(TEST_DIR)/fx_ref.o: $(TEST_DIR)/fx_ref.c $(TEST_DIR)/fx_ref.h $(HDRS)
	@mkdir -p $(@D)
	$(CC) $(CPPFLAGS) $(HOST_CFLAGS) -c $< -o $@

$(HOST_DIR)/obj/%.o: %.c $(HDRS)
	@mkdir -p $(@D)
	$(CC) $(CPPFLAGS) $(HOST_CFLAGS) -c $< -o $@

# the bench's plant integrator must give Python's doubles: no fused multiply-adds
$(HOST_DIR)/obj/$(HOST_SRC_DIR)/%.o: HOST_CFLAGS += -ffp-contract=off

# ---- sanitizer tests -----------------------------------------------------------------------
test: $(TEST_BINS)
	@set -e; for t in $(TEST_BINS); do echo "== $$t"; ./$$t; done

$(TEST_BLD)/test_%: $(TEST_DIR)/test_%.c $(TEST_OBJS) $(HDRS) $(TEST_DIR)/test_check.h
	@mkdir -p $(@D)
	$(CC) $(CPPFLAGS) -I$(TEST_DIR) $(TEST_CFLAGS) $< $(TEST_OBJS) -lm -o $@

$(TEST_BLD)/obj/%.o: %.c $(HDRS) $(TEST_DIR)/fx_ref.h
	@mkdir -p $(@D)
	$(CC) $(CPPFLAGS) -I$(TEST_DIR) $(TEST_CFLAGS) -c $< -o $@

# ---- Cortex-M4 -----------------------------------------------------------------------------
m4: $(M4_LIB)

$(M4_LIB): $(M4_OBJS)
	rm -f $@
	$(ARM_AR) rcs $@ $^

$(M4_DIR)/obj/%.o: %.c $(HDRS)
	@mkdir -p $(@D)
	$(ARM_CC) $(CPPFLAGS) $(M4_CFLAGS) -c $< -o $@

# Image with everything reachable from the src/ API (no startup code: only for inspection).
$(M4_GC_ELF): $(M4_OBJS)
	@roots=$$($(ARM_NM) -g --defined-only $(M4_SRC_OBJS) | awk 'NF == 3 { print "-Wl,-u," $$3 }' | sort -u); \
	echo "$(ARM_CC) $(M4_ARCH) -nostdlib -nostartfiles -Wl,--gc-sections ... -o $@"; \
	$(ARM_CC) $(M4_ARCH) -nostdlib -nostartfiles -Wl,--gc-sections -Wl,--entry=0 \
	    -Wl,--unresolved-symbols=ignore-all $$roots -o $@ $(M4_OBJS) -lgcc

check-nofloat: m4 $(M4_GC_ELF)
	@bad=0; for f in $(SRCS) $(wildcard $(SRC_DIR)/*.h); do \
	    if $(ARM_CC) -fpreprocessed -dD -E -P -x c $$f | grep -wE 'float|double' >/dev/null; then \
	        echo "$$f: uses float/double"; bad=1; fi; done; \
	if [ $$bad -ne 0 ]; then echo "check-nofloat: FAIL: 'float'/'double' in $(SRC_DIR)/ code"; exit 1; fi
	@if $(ARM_NM) -A $(NOFLOAT_OBJS) | grep -E '$(FLOAT_SYMS)'; then \
	    echo "check-nofloat: FAIL: floating-point symbols in the objects above"; exit 1; fi
	@if $(ARM_NM) -A $(M4_GC_ELF) | grep -E '$(FLOAT_SYMS)'; then \
	    echo "check-nofloat: FAIL: floating-point code reachable in the gc-linked image"; exit 1; fi
	@echo "check-nofloat: OK ($(words $(NOFLOAT_OBJS)) objects and the gc-linked image of $(words $(M4_OBJS)): no floating-point symbols)"

size: m4 $(M4_GC_ELF)
	$(ARM_SIZE) -t $(M4_OBJS)
	@echo "gc-linked image (everything reachable from the src/ API):"
	$(ARM_SIZE) $(M4_GC_ELF)

# ---- MISRA ---------------------------------------------------------------------------------
misra:
	$(CPPCHECK) --version
	$(CPPCHECK) $(MISRA_FLAGS) $(MISRA_SRC)

# ---- style ---------------------------------------------------------------------------------
CLANG_FORMAT ?= clang-format
# aseha_config_default.c is generated (tools/gen_fw_config.py --check keeps it current)
FORMAT_FILES := $(filter-out $(SRC_DIR)/aseha_config_default.c,\
                  $(sort $(wildcard $(SRC_DIR)/*.[ch] $(TEST_DIR)/*.[ch] $(HOST_SRC_DIR)/*.[ch])))

format:
	$(CLANG_FORMAT) -i $(FORMAT_FILES)

format-check:
	$(CLANG_FORMAT) --version
	$(CLANG_FORMAT) --dry-run --Werror $(FORMAT_FILES)
	@echo "format-check: OK ($(words $(FORMAT_FILES)) files)"

# ---- PIL: Cortex-M4 under QEMU (targets/cortex-m4, README.md there) -------------------------
#   make pil        host replayer + M4 replayer, bench and application skeleton (OPT=O2|Os)
#   make pil-size   arm-none-eabi-size of the M4 programs and of the ECU task alone
.PHONY: pil pil-size
pil:
	$(MAKE) -C targets/cortex-m4 all

pil-size:
	$(MAKE) -C targets/cortex-m4 size

# ---- Linux virtual ECU: SocketCAN, real time (targets/linux, README.md there) --------------
#   make linux      build/linux/aseha-ecu-linux               host gcc, -O2
#   make linux-san  build/linux/aseha-ecu-linux{,-fd}-san     ASan + UBSan; -fd: the test driver
.PHONY: linux linux-san
linux:
	$(MAKE) -C targets/linux all

linux-san:
	$(MAKE) -C targets/linux san

# ---- fuzzing: libFuzzer harness (fuzz/, README.md there) ------------------------------------
#   make fuzz FUZZ_SECONDS=N   build and fuzz for N s (default 60), corpus in build/fuzz/corpus;
#                              FUZZ_RUNS=M stops after M executions, FUZZ_ARGS=... more options
#   make fuzz-regress          replay fuzz/regressions/* and fuzz/corpus/* once (no fuzzing)
FUZZ_CC      ?= clang
FUZZ_SECONDS ?= 60
FUZZ_RUNS    ?= -1
FUZZ_ARGS    ?=
FUZZ_DIR     := $(BUILD)/fuzz
FUZZ_BIN     := $(FUZZ_DIR)/fuzz_ecu
FUZZ_SAN     := -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all
FUZZ_CFLAGS  := $(WARN) -O1 -g -fno-omit-frame-pointer
.PHONY: fuzz fuzz-build fuzz-regress

fuzz-build: $(FUZZ_BIN)

$(FUZZ_BIN): fuzz/fuzz_ecu.c $(ALL_SRCS) $(HDRS)
	@mkdir -p $(@D)
	$(FUZZ_CC) $(CPPFLAGS) $(FUZZ_CFLAGS) $(FUZZ_SAN) fuzz/fuzz_ecu.c $(ALL_SRCS) -o $@

fuzz: $(FUZZ_BIN)
	@mkdir -p $(FUZZ_DIR)/corpus $(FUZZ_DIR)/artifacts
	$(FUZZ_BIN) -max_total_time=$(FUZZ_SECONDS) -runs=$(FUZZ_RUNS) -print_final_stats=1 \
	    -artifact_prefix=$(FUZZ_DIR)/artifacts/ $(FUZZ_ARGS) $(FUZZ_DIR)/corpus fuzz/corpus

fuzz-regress: $(FUZZ_BIN)
	$(FUZZ_BIN) $(wildcard fuzz/regressions/*.bin) $(wildcard fuzz/corpus/*)

# ---- misc ----------------------------------------------------------------------------------
clean:
	rm -rf $(BUILD)
