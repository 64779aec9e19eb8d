"""The numerical core: numpy arrays and dataclasses, no printing, no I/O."""
