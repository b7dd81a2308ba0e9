"""Sensitivities of the stationary metrics of a batch of designs.

**Sensitivities.** :func:`sensitivities` returns per-design gradients ``d metric / d parameter``
(``jax.jacfwd`` of the stationary metrics, vmapped and chunked like :func:`evaluate`) and
elasticities ``d ln metric / d ln parameter``. A parameter that names several corners moves them
together, so its gradient is the sum of the corners' partial derivatives.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import NamedSharding
from jax.sharding import PartitionSpec as P

from .. import _programs
from .._road.roads import is_stationary
from .._vehicle.vehicle import (
    Vehicle,
)
from .batch import (
    DEFAULT_CHUNK,
    _as_drive,
    _check_devices,
    _chunk,
    _chunk_size,
    _fingerprint,
    _host_leaves,
    _mesh,
    _program,
    _put,
    _to_host,
)
from .columns import SEAT_AXIS_METRICS, _check_metrics, metric_columns
from .progress import Progress
from .sample import _as_ranges, _resolve, parameter_values
from .space import (
    Drive,
    ParameterRange,
)

__all__ = ["Sensitivities", "sensitivities"]


@dataclasses.dataclass(frozen=True)
class Sensitivities:
    """Per-design derivatives of metrics with respect to parameters.

    Attributes:
        metrics: metric column names, (m,).
        parameters: parameter labels, (p,).
        values: (n, m) metric values.
        parameter_values: (n, p) parameter values (mean over the parameter's corners).
        gradient: (n, m, p) ``d metric / d parameter`` (metric unit per parameter unit).
        elasticity: (n, m, p) ``d ln metric / d ln parameter`` (dimensionless).
    """

    metrics: tuple[str, ...]
    parameters: tuple[str, ...]
    values: np.ndarray
    parameter_values: np.ndarray
    gradient: np.ndarray
    elasticity: np.ndarray

    def to_table(self) -> dict[str, np.ndarray]:
        """Columns: the parameters, the metrics, ``grad_<metric>_wrt_<parameter>`` and
        ``elast_<metric>_wrt_<parameter>``."""
        table = {p: self.parameter_values[:, j] for j, p in enumerate(self.parameters)}
        table.update({m: self.values[:, i] for i, m in enumerate(self.metrics)})
        for kind, arr in (("grad", self.gradient), ("elast", self.elasticity)):
            for i, m in enumerate(self.metrics):
                for j, p in enumerate(self.parameters):
                    table[f"{kind}_{m}_wrt_{p}"] = arr[:, i, j]
        return table


_SENSITIVE = ("seat_aw", "head_aw", "comfort", "susp_defl_rms", "tyre_load_ratio", "frequencies")
_SENSITIVE = (*_SENSITIVE, *SEAT_AXIS_METRICS)


def sensitivities(
    designs: Vehicle,
    scenario: Drive | Any | None = None,
    *,
    metrics: Sequence[str] | str = ("seat_aw", "head_aw"),
    parameters: Sequence[str],
    chunk: int = DEFAULT_CHUNK,
    devices: Sequence[Any] | None = None,
    progress: bool = False,
) -> Sensitivities:
    """Gradients and elasticities of stationary metrics for every design of a batch.

    ``jax.jacfwd`` of the metrics with respect to one additive shift per parameter (moving all
    its corners together), vmapped, chunked and sharded as :func:`evaluate`. The elasticity is
    ``gradient * parameter / metric``.

    Arguments:
        designs: a batched :class:`~ride_jax.Vehicle` (one leading axis).
        scenario: a :class:`Drive` with an ISO 8608 road, or a :class:`ride_jax.Scenario`.
        metrics: any of ``seat_aw``, ``head_aw``, ``comfort``, ``susp_defl_rms``,
            ``tyre_load_ratio``, ``frequencies`` (expanded to their columns).
        parameters: parameter labels (``k_susp``, ``k_susp_front``, ``c_seat`` ...).
        chunk, devices, progress: as :func:`evaluate`.

    Returns:
        :class:`Sensitivities`.

    Raises:
        ValueError: for an unknown or non-differentiable metric, an unknown parameter, a road
            that is not ISO 8608, or bad designs or chunk.
    """
    drive = Drive() if scenario is None else _as_drive(scenario)
    names = _check_metrics(metrics, None)
    for m in names:
        if m not in _SENSITIVE:
            raise ValueError(
                f"sensitivities of metric {m!r} are not available; valid: {', '.join(_SENSITIVE)}"
            )
    if isinstance(parameters, str):
        parameters = (parameters,)
    parameters = tuple(parameters)
    if not parameters:
        raise ValueError("parameters must name at least one parameter")
    for p in parameters:
        _resolve(p)
    _as_ranges([ParameterRange(p, 1.0, 2.0) for p in parameters])  # no field set twice
    if not is_stationary(drive.road):
        raise ValueError(
            f"sensitivities need an ISO 8608 road (stationary metrics), got "
            f"{type(drive.road).__name__}"
        )
    leaves, n = _host_leaves(designs)
    devices = _check_devices(devices)
    size = _chunk_size(chunk, n, len(devices))
    columns = tuple(c for m in names for c in metric_columns(m))
    ids = tuple(d.id for d in devices)
    rows = NamedSharding(_mesh(ids), P("designs"))
    treedef = jax.tree.structure(designs)
    program = _program("sensitivities", names, parameters, None, ids, None)
    fingerprint = _fingerprint("sensitivities", names, parameters, None, ids, None)
    speed = jnp.asarray(drive.speed, dtype=float)
    values = np.empty((n, len(columns)))
    grad = np.empty((n, len(columns), len(parameters)))
    with Progress(n, "sensitivities", unit="designs", enabled=progress) as bar:
        for start in range(0, n, size):
            stop = min(start + size, n)
            batch = _put(_chunk(leaves, start, size, n), rows, treedef)
            args = (batch, drive.road, speed)
            v, g = _to_host(_programs.call(program, args, fingerprint=fingerprint))
            values[start:stop] = v[: stop - start]
            grad[start:stop] = g[: stop - start]
            bar.update(stop - start)
    pvals = np.stack([parameter_values(designs, p) for p in parameters], axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        elasticity = grad * pvals[:, None, :] / values[:, :, None]
    return Sensitivities(columns, parameters, values, pvals, grad, elasticity)
