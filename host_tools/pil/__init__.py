"""Processor-in-the-loop: the lnoc firmware on a simulated ATmega328P (simavr)."""
