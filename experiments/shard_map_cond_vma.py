"""Reproducer: rj.evaluate's sub-chunks under jax.shard_map with the VMA type check on.

``ride_jax._design.batch`` maps a device's rows of a chunk in sub-chunks (``lax.map`` with a
batch size) inside ``jax.shard_map``. On an isotropic road not bound to a track width, each
design's coherence interpolant is tested by a ``lax.cond`` whose predicate depends on the design
(``_response.frequency._band_coherence``); with shard_map's ``check_vma=True`` (its default) that
fails to trace on jax 0.9.2 and 0.12.1:

    ValueError: Primitive div requires varying manual axes to match, but got
    [frozenset({'designs'}), frozenset()]. Please open an issue ...

(cond's typing of varying manual axes under shard_map: jax-ml/jax#40823). batch.py passes
``check_vma=False``: this script runs the same evaluation both ways and prints what each gives::

    python experiments/shard_map_cond_vma.py
"""

from __future__ import annotations

import jax

jax.config.update("jax_enable_x64", True)

import ride_jax as rj  # noqa: E402
from ride_jax._design import batch  # noqa: E402

designs = rj.sample(["half_track=0.55:0.95", "k_susp=12000:30000"], 6, seed=3)
road = rj.iso8608_road("C", tracks="isotropic")  # track_width None: each design's own
batch.SUB_CHUNK = 2  # three sub-chunks of 2 in a chunk of 6: the lax.map inside shard_map

original = jax.shard_map


def checked(*args, **kwargs):
    kwargs["check_vma"] = True  # jax's default, as batch.py had it
    return original(*args, **kwargs)


for label, shard_map in (("check_vma=True", checked), ("check_vma=False (batch.py)", original)):
    jax.shard_map = shard_map
    try:
        table = rj.evaluate(designs, rj.Drive(road=road), metrics="seat_aw", chunk=6)
        print(f"{label}: seat_aw {table['seat_aw'].round(6).tolist()}")
    except ValueError as error:
        print(f"{label}: {type(error).__name__}: {str(error).splitlines()[0][:120]}")
jax.shard_map = original
print("jax", jax.__version__)
