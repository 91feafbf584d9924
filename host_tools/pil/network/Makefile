# The ten-board PIL harness: gcc + libsimavr, one binary per model (MODEL_C: the net_model.c
# host_tools/pil/network/build.py wrote, beside the harness's net_config.h), with the boards' own
# frame code (AGENT_DIR/net.c and the firmware's wire.c beside it).
CC      ?= gcc
CFLAGS  ?= -O2 -g -std=gnu11 -Wall -Wextra -Werror
MODEL_C ?= $(error MODEL_C is not set: host_tools/pil/network/build.py writes it)
AGENT_DIR ?= $(error AGENT_DIR is not set: firmware/agent)
WIRE_DIR = $(AGENT_DIR)/..
CFLAGS  += -I/usr/include/simavr -I/usr/include/simavr/avr -I. -I$(dir $(MODEL_C)) -I$(AGENT_DIR) -I$(WIRE_DIR)
BUILD   ?= build
LDLIBS   = -lsimavr -lm

$(BUILD)/net_pil: net_pil.c net_model.h $(MODEL_C) $(dir $(MODEL_C))net_config.h $(AGENT_DIR)/net.c $(AGENT_DIR)/net.h \
              $(WIRE_DIR)/wire.c $(WIRE_DIR)/wire.h | $(BUILD)
	$(CC) $(CFLAGS) net_pil.c $(MODEL_C) $(AGENT_DIR)/net.c $(WIRE_DIR)/wire.c -o $@ $(LDLIBS)
$(BUILD):
	mkdir -p $@
