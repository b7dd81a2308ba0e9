"""Roads: every road kind (ISO 8608 random, events, sines, measured profiles, OpenCRG), the wheel
inputs a road gives a vehicle, profile PSD estimation and the IRI.

A road kind subclasses :class:`ride_jax._road.base.Road` (one file, or a few lines in a test).
Submodules load on first attribute access (``ride_jax._road.wheel_inputs``), as the package's own
private modules do."""

import importlib


def __getattr__(name: str):
    if name.startswith("__"):
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    try:
        return importlib.import_module(f".{name}", __name__)
    except ModuleNotFoundError:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
