"""Test configuration: float64 everywhere, as the command line uses."""

import jax

jax.config.update("jax_enable_x64", True)
