# The PIL harness: gcc + libsimavr (Debian: simavr libsimavr-dev libsimavrparts1).
CC      ?= gcc
CFLAGS  ?= -O2 -g -std=gnu11 -Wall -Wextra -Werror
CFLAGS  += -I/usr/include/simavr -I/usr/include/simavr/avr
BUILD   ?= build
LDLIBS   = -lsimavr -lm

$(BUILD)/pil: pil.c motor.c motor.h | $(BUILD)
	$(CC) $(CFLAGS) pil.c motor.c -o $@ $(LDLIBS)
$(BUILD):
	mkdir -p $@
.PHONY: clean
clean:
	rm -rf $(BUILD)
