# PIL programs for the Cortex-M4 under QEMU (mps2-an386) and their host builds.
#
#   make            all programs below
#   make host       $(OUT)/host/pil_replay            replayer, native (stdio)
#   make m4         $(OUT)/m4-$(OPT)/pil_replay.elf   replayer on the target (semihosting)
#                   $(OUT)/m4-$(OPT)/pil_bench.elf    instruction budget (SysTick under -icount)
#                   $(OUT)/m4-$(OPT)/pil_app.elf      integration skeleton (app/)
#   make size       arm-none-eabi-size of the images and of the ECU task alone
#   make clean
#
# OPT=O2 (default) or OPT=Os selects the optimisation of the firmware and the programs.
# Called from firmware/Makefile (make -C firmware pil ...) or directly; paths are relative to
# this directory.  The firmware sources are compiled here with the flags below (not taken from
# firmware/build), so this build does not depend on the other targets.

FW        := ../..
OUT       := $(FW)/build/cortex-m4
OPT       ?= O2
SRCS      := $(sort $(wildcard $(FW)/src/*.c) $(wildcard $(FW)/generated/*.c))
COMMON    := ../common
HDRS      := $(sort $(wildcard $(FW)/src/*.h $(FW)/generated/*.h *.h app/*.h $(COMMON)/*.h))
WARN      := -std=c99 -Wall -Wextra -Werror -pedantic -Wconversion -Wsign-conversion
CPPFLAGS  := -I$(FW)/src -I$(FW)/generated -I. -Iapp -I$(COMMON)

CC        ?= cc
HOST_DIR  := $(OUT)/host
HOST_CFLAGS := $(WARN) -O2 -g

ARM_PREFIX ?= arm-none-eabi-
ARM_CC    := $(ARM_PREFIX)gcc
ARM_SIZE  := $(ARM_PREFIX)size
M4_DIR    := $(OUT)/m4-$(OPT)
M4_ARCH   := -mcpu=cortex-m4 -mthumb -mfloat-abi=soft
M4_CFLAGS := $(WARN) $(M4_ARCH) -$(OPT) -g -ffunction-sections -fdata-sections
M4_LDFLAGS := $(M4_ARCH) -nostartfiles --specs=nano.specs -T mps2_an386.ld -Wl,--gc-sections
M4_LIBS   := -Wl,--start-group -lc -lgcc -Wl,--end-group

FW_M4_OBJS := $(patsubst $(FW)/%.c,$(M4_DIR)/fw/%.o,$(SRCS))
RT_M4_OBJS := $(M4_DIR)/startup.o $(M4_DIR)/semihost.o $(M4_DIR)/pil_io_sh.o $(M4_DIR)/pil_vec.o
FW_HOST_OBJS := $(patsubst $(FW)/%.c,$(HOST_DIR)/fw/%.o,$(SRCS))

.PHONY: all host m4 size clean
.SECONDARY:

all: host m4

host: $(HOST_DIR)/pil_replay

m4: $(M4_DIR)/pil_replay.elf $(M4_DIR)/pil_bench.elf $(M4_DIR)/pil_app.elf

$(HOST_DIR)/pil_replay: replay.c pil_vec.c pil_io_host.c $(FW_HOST_OBJS) $(HDRS)
	@mkdir -p $(@D)
	$(CC) $(CPPFLAGS) $(HOST_CFLAGS) replay.c pil_vec.c pil_io_host.c $(FW_HOST_OBJS) -o $@

$(HOST_DIR)/fw/%.o: $(FW)/%.c $(HDRS)
	@mkdir -p $(@D)
	$(CC) $(CPPFLAGS) $(HOST_CFLAGS) -c $< -o $@

$(M4_DIR)/fw/%.o: $(FW)/%.c $(HDRS)
	@mkdir -p $(@D)
	$(ARM_CC) $(CPPFLAGS) $(M4_CFLAGS) -c $< -o $@

$(M4_DIR)/%.o: %.c $(HDRS)
	@mkdir -p $(@D)
	$(ARM_CC) $(CPPFLAGS) $(M4_CFLAGS) -c $< -o $@

$(M4_DIR)/app/%.o: app/%.c $(HDRS)
	@mkdir -p $(@D)
	$(ARM_CC) $(CPPFLAGS) $(M4_CFLAGS) -c $< -o $@

# the target-independent task glue shared with targets/linux (../common/ecu_task.[ch])
$(M4_DIR)/common/%.o: $(COMMON)/%.c $(HDRS)
	@mkdir -p $(@D)
	$(ARM_CC) $(CPPFLAGS) $(M4_CFLAGS) -c $< -o $@

$(M4_DIR)/pil_replay.elf: $(M4_DIR)/replay.o $(RT_M4_OBJS) $(FW_M4_OBJS) mps2_an386.ld
	$(ARM_CC) $(M4_LDFLAGS) -Wl,-Map=$(@:.elf=.map) $(filter %.o,$^) $(M4_LIBS) -o $@

$(M4_DIR)/pil_bench.elf: $(M4_DIR)/bench.o $(RT_M4_OBJS) $(FW_M4_OBJS) mps2_an386.ld
	$(ARM_CC) $(M4_LDFLAGS) -Wl,-Map=$(@:.elf=.map) $(filter %.o,$^) $(M4_LIBS) -o $@

APP_OBJS := $(M4_DIR)/common/ecu_task.o $(M4_DIR)/app/can_drv_file.o $(M4_DIR)/app/main.o

$(M4_DIR)/pil_app.elf: $(APP_OBJS) $(RT_M4_OBJS) $(FW_M4_OBJS) mps2_an386.ld
	$(ARM_CC) $(M4_LDFLAGS) -Wl,-Map=$(@:.elf=.map) $(filter %.o,$^) $(M4_LIBS) -o $@

# The ECU task alone: the application's task module (../common/ecu_task.c) and what it reaches in the
# firmware, linked with --gc-sections from its entry points (no startup, no I/O, no harness).
$(M4_DIR)/task_only.elf: $(M4_DIR)/common/ecu_task.o $(FW_M4_OBJS)
	$(ARM_CC) $(M4_ARCH) -nostartfiles --specs=nano.specs -Wl,--gc-sections -Wl,--entry=ecu_task_init \
	    -Wl,-u,ecu_task_rx -Wl,-u,ecu_task_timer -Wl,-u,ecu_task_deadline -Wl,-u,ecu_task_init \
	    -Wl,-Map=$(@:.elf=.map) $(filter %.o,$^) $(M4_LIBS) -o $@

size: m4 $(M4_DIR)/task_only.elf
	$(ARM_SIZE) $(M4_DIR)/pil_replay.elf $(M4_DIR)/pil_bench.elf $(M4_DIR)/pil_app.elf $(M4_DIR)/task_only.elf

clean:
	rm -rf $(OUT)
