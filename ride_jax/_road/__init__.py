"""Roads: every road kind (ISO 8608 random, events, sines, measured profiles, OpenCRG), the wheel
inputs a road gives a vehicle, profile PSD estimation and the IRI.

A road kind subclasses :class:`ride_jax._road.base.Road` (one file, or a few lines in a test)."""
