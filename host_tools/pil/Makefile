# The PIL harness: gcc + libsimavr (Debian: simavr libsimavr-dev libsimavrparts1), one binary
# per plant: PLANT_C is the pil_plant.c host_tools/pil/plant.py wrote for the model, EXTRA_SRC
# the C files its plant needs (the reference motor: motor.c), EXTRA_INC their directories.
CC      ?= gcc
CFLAGS  ?= -O2 -g -std=gnu11 -Wall -Wextra -Werror
CFLAGS  += -Wno-unused-function -I/usr/include/simavr -I/usr/include/simavr/avr -I. $(addprefix -I,$(EXTRA_INC))
BUILD   ?= build
PLANT_C ?= $(error PLANT_C is not set: lnoc pil writes it (host_tools/pil/plant.py))
LDLIBS   = -lsimavr -lm

$(BUILD)/pil: pil.c pil_plant.h $(PLANT_C) $(EXTRA_SRC) | $(BUILD)
	$(CC) $(CFLAGS) pil.c $(PLANT_C) $(EXTRA_SRC) -o $@ $(LDLIBS)
$(BUILD):
	mkdir -p $@
.PHONY: clean
clean:
	rm -rf $(BUILD)
