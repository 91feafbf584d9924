"""The ten-board PIL of a consensus model: every agent's firmware on its own simulated
ATmega328P, their plants, and the network between them (docs/network-pil.md)."""
