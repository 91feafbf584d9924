"""The networked PIL: every board's firmware on its own simulated ATmega328P, their plants and
sensors, and the network between them (docs/network-pil.md): the ten agents of a consensus model,
or a chapter-6 manipulator's one board with the true arm."""
