# The board firmware of the networked PIL (docs/network-pil.md): one ELF per board (a consensus
# agent, or a manipulator's one board), from its generated controller and the runtime here, with
# firmware/'s uart.c (receive side on), wire.c and timing.c by path.
#
#   make -C firmware/agent GEN_DIR=<dir with MODEL.h/.c> NET_DIR=<dir with net_config.h> MODEL=consensus10_a3 BUILD=<dir>
#
# net_config.h is written by host_tools/pil/network/build.py from the model: the board's number,
# its neighbours, the frames' float counts, the baud rate and how the frames fill the inputs struct
# and take the outputs.
MODEL   ?= $(error MODEL is not set: the agent's controller, e.g. consensus10_a3)
GEN_DIR ?= $(error GEN_DIR is not set: the directory of MODEL.h/.c)
NET_DIR ?= $(error NET_DIR is not set: the directory of net_config.h)
BUILD   ?= build/$(MODEL)
MCU      = atmega328p
F_CPU    = 16000000UL
CC       = avr-gcc
FW       = ..
MODEL_UC = $(shell echo $(MODEL) | tr a-z A-Z)

CFLAGS_COMMON = -mmcu=$(MCU) -DF_CPU=$(F_CPU) -Os -std=c99 -Wall -Wextra -Werror \
                -ffunction-sections -fdata-sections -fstack-usage -DLNOC_UART_RX \
                -DLNOC_MODEL=$(MODEL) -DLNOC_MODEL_UC=$(MODEL_UC) -DLNOC_MODEL_HEADER=$(MODEL).h \
                -I. -I$(FW) -I$(GEN_DIR) -I$(NET_DIR)
CFLAGS_FW = $(CFLAGS_COMMON) -Wdouble-promotion -Wshadow
LDFLAGS   = -mmcu=$(MCU) -Wl,--gc-sections -Wl,--relax   # relax: rcall/rjmp where they reach (flash for the big steps)
HEADERS   = $(wildcard *.h) $(wildcard $(FW)/*.h) $(NET_DIR)/net_config.h $(GEN_DIR)/$(MODEL).h

OBJS = $(BUILD)/obj/main.o $(BUILD)/obj/net.o $(BUILD)/obj/wire.o $(BUILD)/obj/uart.o $(BUILD)/obj/timing.o $(BUILD)/obj/$(MODEL).o

.PHONY: all clean
all: $(BUILD)/agent.elf

$(BUILD)/obj/%.o: %.c $(HEADERS) | $(BUILD)/obj
	$(CC) $(CFLAGS_FW) -c $< -o $@
$(BUILD)/obj/%.o: $(FW)/%.c $(HEADERS) | $(BUILD)/obj
	$(CC) $(CFLAGS_FW) -c $< -o $@
$(BUILD)/obj/$(MODEL).o: $(GEN_DIR)/$(MODEL).c $(GEN_DIR)/$(MODEL).h | $(BUILD)/obj
	$(CC) $(CFLAGS_COMMON) -c $< -o $@
$(BUILD)/agent.elf: $(OBJS)
	$(CC) $(LDFLAGS) $^ -lm -o $@
$(BUILD)/obj:
	mkdir -p $@
clean:
	rm -rf $(BUILD)
