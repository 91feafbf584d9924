# lnoc firmware for the Arduino UNO (ATmega328P, 16 MHz), avr-libc, no Arduino core.
#
#   make GEN_DIR=/path/to/generated MODEL=dc_motor        # BUILD/lnoc_fw.elf and .hex
#   make GEN_DIR=... replay                               # BUILD/replay.elf (lnoc replay --target avr-sim)
#   make GEN_DIR=... bench                                # BUILD/bench.elf (per-block cycles)
#   make GEN_DIR=... size [SIZE_JSON=1]                   # flash, .data+.bss, worst-case stack
#
# GEN_DIR holds MODEL.h and MODEL.c from `lnoc generate MODEL --out GEN_DIR`, the adapter
# lnoc_io.h/.c and the telemetry packer MODEL_telemetry.h/.c (both written by `lnoc build`
# from the model's I/O map; made here from MODEL.h with the default rig when missing).
# A relative GEN_DIR (or BUILD) is taken from where make was called: make -C firmware GEN_DIR=gen works.
# Upload: lnoc flash MODEL --port /dev/ttyACM0, or lnoc flash BUILD/lnoc_fw.hex --port ... (avrdude through
# the bootloader, after checking the port and that the image leaves the boot section free).

MODEL    ?= dc_motor
BUILD    ?= build/$(MODEL)
# make -C changes directory first; $(PWD), which the calling shell sets, is still the caller's directory
CALLER_DIR := $(or $(PWD),$(CURDIR))
from_caller = $(abspath $(if $(filter /%,$(1)),$(1),$(CALLER_DIR)/$(1)))
ifeq ($(origin GEN_DIR),undefined)
GEN_DIR   = $(error GEN_DIR is not set: make GEN_DIR=<dir with $(MODEL).h/.c>)
else
override GEN_DIR := $(call from_caller,$(GEN_DIR))
endif
ifneq ($(origin BUILD),file)
override BUILD := $(call from_caller,$(BUILD))
endif
MCU       = atmega328p
F_CPU     = 16000000UL
PYTHON   ?= python3

CC       = avr-gcc
OBJCOPY  = avr-objcopy
MODEL_UC = $(shell echo $(MODEL) | tr a-z A-Z)

CFLAGS_COMMON = -mmcu=$(MCU) -DF_CPU=$(F_CPU) -Os -std=c99 -Wall -Wextra -Werror \
                -ffunction-sections -fdata-sections -fstack-usage \
                -DLNOC_MODEL=$(MODEL) -DLNOC_MODEL_UC=$(MODEL_UC) -DLNOC_MODEL_HEADER=$(MODEL).h \
                -DLNOC_TELEMETRY_HEADER=$(MODEL)_telemetry.h \
                -I. -I$(GEN_DIR) $(CFLAGS_EXTRA)
# The generated step is compiled for speed (-O2: fewer register spills around the float calls,
# measured 1-7 % fewer cycles a step for 30-280 B more flash); STEP_OPT=-Os when flash is tight.
STEP_OPT ?= -O2
CFLAGS_STEP = $(CFLAGS_COMMON) $(STEP_OPT)
# The firmware's own files also refuse silent float->double promotion.
CFLAGS_FW = $(CFLAGS_COMMON) -Wdouble-promotion -Wshadow
LDFLAGS   = -mmcu=$(MCU) -Wl,--gc-sections
LDLIBS    = -lm

FW_SRC     = main.c encoder.c adc.c params.c wire.c uart.c timing.c
REPLAY_SRC = replay.c uart.c timing.c
BENCH_SRC  = replay.c uart.c timing.c bench.c

.PHONY: all replay bench size clean
all: $(BUILD)/lnoc_fw.elf $(BUILD)/lnoc_fw.hex
replay: $(BUILD)/replay.elf
bench: $(BUILD)/bench.elf

# --- control firmware ------------------------------------------------------------
$(BUILD)/fw/%.o: %.c $(wildcard *.h) $(GEN_DIR)/$(MODEL).h | $(BUILD)/fw
	$(CC) $(CFLAGS_FW) -c $< -o $@
$(BUILD)/fw/$(MODEL).o: $(GEN_DIR)/$(MODEL).c $(GEN_DIR)/$(MODEL).h | $(BUILD)/fw
	$(CC) $(CFLAGS_STEP) -c $< -o $@
$(BUILD)/fw/$(MODEL)_telemetry.o: $(GEN_DIR)/$(MODEL)_telemetry.c $(GEN_DIR)/$(MODEL)_telemetry.h | $(BUILD)/fw
	$(CC) $(CFLAGS_COMMON) -c $< -o $@
$(BUILD)/fw/lnoc_io.o: $(GEN_DIR)/lnoc_io.c $(GEN_DIR)/lnoc_io.h $(wildcard *.h) | $(BUILD)/fw
	$(CC) $(CFLAGS_FW) -c $< -o $@
$(addprefix $(BUILD)/fw/,$(FW_SRC:.c=.o)): $(GEN_DIR)/$(MODEL)_telemetry.h $(GEN_DIR)/lnoc_io.h
$(BUILD)/lnoc_fw.elf: $(addprefix $(BUILD)/fw/,$(FW_SRC:.c=.o)) $(BUILD)/fw/$(MODEL).o $(BUILD)/fw/$(MODEL)_telemetry.o \
                      $(BUILD)/fw/lnoc_io.o
	$(CC) $(LDFLAGS) $^ $(LDLIBS) -o $@

# --- replay build: inputs in over the UART, outputs back (1 Mbaud) ----------------
REPLAY_FLAGS = -DLNOC_UART_RX
$(BUILD)/replay/%.o: %.c $(wildcard *.h) $(GEN_DIR)/$(MODEL).h | $(BUILD)/replay
	$(CC) $(CFLAGS_FW) $(REPLAY_FLAGS) -c $< -o $@
$(BUILD)/replay/$(MODEL).o: $(GEN_DIR)/$(MODEL).c $(GEN_DIR)/$(MODEL).h | $(BUILD)/replay
	$(CC) $(CFLAGS_STEP) $(REPLAY_FLAGS) -c $< -o $@
$(BUILD)/replay.elf: $(addprefix $(BUILD)/replay/,$(REPLAY_SRC:.c=.o)) $(BUILD)/replay/$(MODEL).o
	$(CC) $(LDFLAGS) $^ $(LDLIBS) -o $@

# --- bench build: the replay build with LNOC_BLOCK_HOOK reading TCNT1 --------------
BENCH_FLAGS = $(REPLAY_FLAGS) -DLNOC_BENCH -include bench_hook.h
$(BUILD)/bench/%.o: %.c $(wildcard *.h) $(GEN_DIR)/$(MODEL).h | $(BUILD)/bench
	$(CC) $(CFLAGS_FW) $(BENCH_FLAGS) -c $< -o $@
$(BUILD)/bench/$(MODEL).o: $(GEN_DIR)/$(MODEL).c $(GEN_DIR)/$(MODEL).h | $(BUILD)/bench
	$(CC) $(CFLAGS_STEP) $(BENCH_FLAGS) -c $< -o $@
$(BUILD)/bench.elf: $(addprefix $(BUILD)/bench/,$(BENCH_SRC:.c=.o)) $(BUILD)/bench/$(MODEL).o
	$(CC) $(LDFLAGS) $^ $(LDLIBS) -o $@

# The generated adapter and telemetry packer (docs/telemetry.md), only when missing (lnoc build
# writes them from the model's I/O map): the model's map if it loads by name, else the default rig.
$(GEN_DIR)/$(MODEL)_telemetry.c $(GEN_DIR)/$(MODEL)_telemetry.h $(GEN_DIR)/lnoc_io.c $(GEN_DIR)/lnoc_io.h &: | $(GEN_DIR)/$(MODEL).h
	cd .. && $(PYTHON) -m host_tools.pil.telemetry_files $(GEN_DIR) $(MODEL)

%.hex: %.elf
	$(OBJCOPY) -O ihex -R .eeprom $< $@

$(BUILD)/fw $(BUILD)/replay $(BUILD)/bench:
	mkdir -p $@

size: all
	$(PYTHON) tools/size_report.py $(BUILD)/lnoc_fw.elf $(BUILD)/fw $(if $(SIZE_JSON),--json)

clean:
	rm -rf $(BUILD)
