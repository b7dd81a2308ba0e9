"""The application: the ``ride-jax`` command line, its plots, the paper's reproduction, and the
speed machinery that belongs to it (the disk cache of compiled and exported programs, XLA flags).
Nothing below imports this package."""
