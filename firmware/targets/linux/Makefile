# The Linux virtual ECU (README.md): the firmware and the task glue of ../common on SocketCAN.
#
#   make         $(OUT)/aseha-ecu-linux          -O2, the SocketCAN driver (lcan_socketcan.c)
#   make san     $(OUT)/aseha-ecu-linux-san      ASan + UBSan, the SocketCAN driver
#                $(OUT)/aseha-ecu-linux-fd-san   ASan + UBSan, the fd driver (lcan_fd.c): an
#                                                inherited AF_UNIX socket instead of an interface,
#                                                for the host tests (tests/test_linux_ecu.py)
#   make clean
#
# Called from firmware/Makefile (make -C firmware linux / linux-san) or directly; paths are
# relative to this directory.  The firmware (src/, generated/) and ecu_task.c are compiled as C99
# with the firmware's warnings (-Werror); only the target glue here adds -D_GNU_SOURCE (ppoll,
# prctl, SO_TIMESTAMPNS, M_PI).  Nothing here depends on the other targets' builds.

FW        := ../..
COMMON    := ../common
OUT       := $(FW)/build/linux
HDRS      := $(sort $(wildcard $(FW)/src/*.h $(FW)/generated/*.h $(COMMON)/*.h *.h))
WARN      := -std=c99 -Wall -Wextra -Werror -pedantic -Wconversion -Wsign-conversion
CPPFLAGS  := -I$(FW)/src -I$(FW)/generated -I$(COMMON) -I.
GLUE_DEFS := -D_GNU_SOURCE
GLUE      := main.c lcan_io.c hist.c ref_sine.c
LIBS      := -lm

CC        ?= cc
OPT_FLAGS := -O2 -g
SAN       := -fsanitize=undefined,address -fno-sanitize-recover=all
SAN_FLAGS := -O1 -g -fno-omit-frame-pointer $(SAN) -DECU_LINUX_NO_MLOCK

FW_SRCS   := $(sort $(wildcard $(FW)/src/*.c) $(wildcard $(FW)/generated/*.c))

# objects per variant V: $(OUT)/obj-V/fw/{src,generated}/*.o, obj-V/common/*.o, obj-V/*.o
fw_objs   = $(patsubst $(FW)/%.c,$(OUT)/obj-$(1)/fw/%.o,$(FW_SRCS)) $(OUT)/obj-$(1)/common/ecu_task.o

REL_FW    := $(call fw_objs,rel)
REL_GLUE  := $(patsubst %.c,$(OUT)/obj-rel/%.o,$(GLUE) lcan_socketcan.c)
SAN_FW    := $(call fw_objs,san)
SAN_GLUE  := $(patsubst %.c,$(OUT)/obj-san/%.o,$(GLUE))

.PHONY: all san clean
.SECONDARY:

all: $(OUT)/aseha-ecu-linux

san: $(OUT)/aseha-ecu-linux-san $(OUT)/aseha-ecu-linux-fd-san

$(OUT)/aseha-ecu-linux: $(REL_FW) $(REL_GLUE)
	$(CC) $(OPT_FLAGS) $^ $(LIBS) -o $@

$(OUT)/aseha-ecu-linux-san: $(SAN_FW) $(SAN_GLUE) $(OUT)/obj-san/lcan_socketcan.o
	$(CC) $(SAN_FLAGS) $^ $(LIBS) -o $@

$(OUT)/aseha-ecu-linux-fd-san: $(SAN_FW) $(SAN_GLUE) $(OUT)/obj-san/lcan_fd.o
	$(CC) $(SAN_FLAGS) $^ $(LIBS) -o $@

# firmware and ../common: strict C99, no feature macros
$(OUT)/obj-rel/fw/%.o: $(FW)/%.c $(HDRS)
	@mkdir -p $(@D)
	$(CC) $(CPPFLAGS) $(WARN) $(OPT_FLAGS) -c $< -o $@

$(OUT)/obj-san/fw/%.o: $(FW)/%.c $(HDRS)
	@mkdir -p $(@D)
	$(CC) $(CPPFLAGS) $(WARN) $(SAN_FLAGS) -c $< -o $@

$(OUT)/obj-rel/common/%.o: $(COMMON)/%.c $(HDRS)
	@mkdir -p $(@D)
	$(CC) $(CPPFLAGS) $(WARN) $(OPT_FLAGS) -c $< -o $@

$(OUT)/obj-san/common/%.o: $(COMMON)/%.c $(HDRS)
	@mkdir -p $(@D)
	$(CC) $(CPPFLAGS) $(WARN) $(SAN_FLAGS) -c $< -o $@

# target glue: C99 + _GNU_SOURCE
$(OUT)/obj-rel/%.o: %.c $(HDRS)
	@mkdir -p $(@D)
	$(CC) $(CPPFLAGS) $(GLUE_DEFS) $(WARN) $(OPT_FLAGS) -c $< -o $@

$(OUT)/obj-san/%.o: %.c $(HDRS)
	@mkdir -p $(@D)
	$(CC) $(CPPFLAGS) $(GLUE_DEFS) $(WARN) $(SAN_FLAGS) -c $< -o $@

clean:
	rm -rf $(OUT)
