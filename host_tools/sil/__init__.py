"""Software-in-the-loop: the generated C, compiled with gcc, against the Python
reference (open loop) and against an accurately integrated plant (closed loop)."""
