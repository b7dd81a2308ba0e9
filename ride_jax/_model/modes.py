"""Modal analysis: natural frequencies, damping ratios, mode shapes and mode labels."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from .. import _programs
from .._vehicle.vehicle import Vehicle
from .assembly import PAPER_MODE_LABELS, Model, as_model, checked, layout, refuse_invalid

__all__ = [
    "MODE_LABELS",
    "Modes",
    "assign_labels",
    "label_modes",
    "labelled_frequencies",
    "modes",
    "natural_frequencies",
    "undamped_modes",
]

# One label per DOF: a mode takes the label of the DOF holding most of its kinetic energy.
# A vehicle with extra occupants appends one label per extra DOF (``seat@passenger``,
# ``upper_torso`` for a Boileau-Rakheja driver): ``Modes.label_names``, ``Model.layout``.
MODE_LABELS: tuple[str, ...] = PAPER_MODE_LABELS


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Modes:
    """Modes of one vehicle (or a batch, with leading axes), sorted by undamped frequency.

    Attributes:
        frequency_hz: undamped natural frequencies, Hz, shape (10,).
        damped_frequency_hz: damped natural frequencies (imaginary part of the state-space
            eigenvalue / 2 pi), Hz, (10,); 0 for an overdamped mode.
        damping_ratio: damping ratios of the state-space eigenvalues, (10,).
        shapes: mass-normalised undamped mode shapes, one per column, (10, 10), DOF order of
            :data:`ride_jax.DOF_NAMES`.
        energy_share: kinetic-energy share of each DOF (rows) in each mode (columns), (10, 10).
        label_index: index into ``label_names`` of each mode, (10,) int.
        label_names: (static) the label of each DOF: :data:`MODE_LABELS` for the paper's car,
            followed by one per extra DOF (``head@passenger``, ``seat@passenger``, ...) for a
            vehicle with extra occupants. Shapes are (n, n) for its n DOF.
    """

    frequency_hz: jax.Array
    damped_frequency_hz: jax.Array
    damping_ratio: jax.Array
    shapes: jax.Array
    energy_share: jax.Array
    label_index: jax.Array
    label_names: tuple[str, ...] = dataclasses.field(default=MODE_LABELS, metadata={"static": True})

    @property
    def labels(self) -> list[str]:
        """Mode labels of a single vehicle, in frequency order."""
        idx = np.asarray(self.label_index)  # numpy: iterating a jax array compiles _unstack
        if idx.ndim != 1:
            raise ValueError("labels needs a single vehicle's modes; index the batch first")
        return [self.label_names[int(i)] for i in idx]


def natural_frequencies(vehicle: Vehicle | Model) -> jax.Array:
    """Undamped natural frequencies of one vehicle, Hz, ascending, shape (10,).

    Solves ``K v = w^2 M v`` as the symmetric problem ``M^-1/2 K M^-1/2``; differentiable.

    Arguments:
        vehicle: a single :class:`Vehicle` or its :class:`~ride_jax.Model`.
    """
    return undamped_modes(vehicle)[0]


def _entry(program, vehicle: Vehicle | Model, what: str):
    """Run one of this module's programs on a checked vehicle or model: one compiled program
    for a concrete design (eagerly, its ~200 operations would each be a program of their own).
    Its outputs are arrays or tuples of arrays, so that the command line can keep the traced
    program on disk (jax.export serialises those without registered classes)."""
    args = (checked(vehicle, what),)
    out = _programs.call(program, args, fingerprint=f"modes.{what}", one_design=True)
    return refuse_invalid(args[0], out, what)  # a concrete design that cannot exist: ValueError


def undamped_modes(vehicle: Vehicle | Model) -> tuple[jax.Array, jax.Array]:
    """Undamped frequencies (Hz, ascending, (10,)) and mass-normalised shapes (10, 10, columns).

    ``shapes^T M shapes = I``. Differentiable for distinct frequencies.
    """
    return _entry(_undamped_modes, vehicle, "undamped_modes")


def undamped_eigen(model: Model) -> tuple[jax.Array, jax.Array, jax.Array]:
    """The undamped eigenproblem ``K v = w^2 M v`` of an assembled model, as the symmetric
    ``M^-1/2 K M^-1/2 u = w^2 u`` (plain jnp: jit, vmap, differentiable for distinct w^2).

    The one ``eigh`` of the modes, the mode labels and the stationary response's quadrature
    grid (``ride_jax._response.frequency``): a program that needs two of them takes this once
    and hands it to both (XLA does not merge two equal ``eigh`` calls inside the sweep's
    ``lax.map`` of sub-chunks; issue 41).

    Returns:
        ``(w2, u, s)``: squared undamped circular frequencies (rad^2/s^2, ascending, (n,)),
        their orthonormal eigenvectors (columns, (n, n)) and ``s = diag(M)^-1/2`` (n,), so that
        the mass-normalised shapes are ``s[:, None] * u``.
    """
    # M is diagonal by construction (every DOF is a separate mass or a principal rotation).
    s = 1.0 / jnp.sqrt(jnp.diag(model.matrices.M))
    w2, u = jnp.linalg.eigh(s[:, None] * model.matrices.K * s[None, :])
    return w2, u, s


def _frequencies_and_shapes(eigen) -> tuple[jax.Array, jax.Array]:
    """Undamped frequencies (Hz) and mass-normalised shapes of :func:`undamped_eigen`'s result."""
    w2, u, s = eigen
    return jnp.sqrt(jnp.clip(w2, 0.0, None)) / (2 * jnp.pi), s[:, None] * u


@jax.jit
def _undamped_modes(vehicle: Vehicle | Model) -> tuple[jax.Array, jax.Array]:
    return _frequencies_and_shapes(undamped_eigen(as_model(vehicle)))


def assign_labels(score: jax.Array) -> jax.Array:
    """Assign each column of ``score`` (rows x cols, rows >= cols) a distinct row, best score
    first: the largest entry's row to its column, then the largest among the remaining rows
    and columns, and so on (ties to the first entry in row-major order, NaN as the largest).

    Returns the row index chosen for each column, (cols,) int. Plain jnp, so it jits and vmaps.

    In rounds rather than one entry at a time: each round assigns every remaining entry that is
    the first maximum of both its row and its column. Those are exactly the entries the greedy
    order takes next (no other entry can take their row or column before them), and each round
    has at least one (the first maximum of all), so the result is the greedy one. A car's ten
    modes take 2-4 rounds against 10 steps: 1.6 against 5.7 us a design (lax.map chunks of
    8, one device), about 1 % of the default sweep table's chunk program (issue 41).
    """
    n_rows, n_cols = score.shape
    columns = jnp.arange(n_cols)

    def unassigned(state):  # at most n_cols rounds, whatever the scores (-inf ones too)
        return jnp.any(state[0] < 0) & (state[2] < n_cols)

    def round_(state):
        assigned, s, rounds = state
        best_row = jnp.argmax(s, axis=0)  # first maximum of each column
        best_col = jnp.argmax(s, axis=1)  # and of each row
        take = (best_col[best_row] == columns) & (assigned < 0)
        assigned = jnp.where(take, best_row, assigned)
        taken_row = jnp.zeros(n_rows, dtype=bool).at[best_row].max(take)
        s = jnp.where(taken_row[:, None] | (assigned >= 0)[None, :], -jnp.inf, s)
        return assigned, s, rounds + 1

    start = (jnp.full((n_cols,), -1), score, 0)
    return jax.lax.while_loop(unassigned, round_, start)[0]


def label_modes(m: jax.Array, shapes: jax.Array) -> tuple[jax.Array, jax.Array]:
    """The one mode labelling of ride_jax: each mode takes the DOF of most kinetic energy.

    Labels are distinct: the largest energy share of all (mode, DOF) pairs is assigned first,
    then the largest among the remaining modes and DOFs, and so on.

    Arguments:
        m: (10,) diagonal of the mass matrix (kg, kg m^2).
        shapes: (10, 10) undamped mode shapes, one per column (:func:`undamped_modes`).

    Returns:
        ``(label_index, energy_share)``: (10,) int index into :data:`MODE_LABELS` of each mode,
        and (10, 10) kinetic-energy share of each DOF (rows) in each mode (columns).
    """
    energy = m[:, None] * shapes**2  # columns sum to 1 for mass-normalised shapes
    return assign_labels(jax.lax.stop_gradient(energy)), energy


def labelled_frequencies(vehicle: Vehicle | Model) -> jax.Array:
    """Undamped natural frequency of each labelled mode, Hz, (n,) in :data:`MODE_LABELS` order.

    Entry ``i`` is the frequency of the mode labelled ``MODE_LABELS[i]`` (``[4]`` is pitch; for
    a vehicle with extra DOFs the entries after the tenth follow ``Model.layout.mode_labels``), by
    :func:`label_modes`. Differentiable for distinct frequencies (the labels are piecewise
    constant), ``jax.vmap``-able; NaN for an invalid traced design. Two nearly degenerate modes
    that share their energy almost equally between two DOFs (the wheel hops of some designs,
    hundredths of a hertz apart) can swap labels under round-off, e.g. between one process and
    a sharded batch: the set of frequencies is the same, which of them is labelled which is not.

    Arguments:
        vehicle: a single :class:`Vehicle` or its :class:`~ride_jax.Model`.
    """
    return _entry(_labelled_frequencies, vehicle, "labelled_frequencies")


@jax.jit
def _labelled_frequencies(vehicle: Vehicle | Model) -> jax.Array:
    model = as_model(vehicle)
    return model_labelled_frequencies(model, undamped_eigen(model))


def model_labelled_frequencies(model: Model, eigen) -> jax.Array:
    """:func:`labelled_frequencies` of an assembled model from its :func:`undamped_eigen`
    (plain jnp)."""
    freq, shapes = _frequencies_and_shapes(eigen)
    label_index, _ = label_modes(jnp.diag(model.matrices.M), shapes)
    # Scatter by label: label_index is a permutation, so each label gets exactly one mode.
    return jnp.zeros_like(freq).at[label_index].set(freq)


@jax.custom_jvp
def _eig(a: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Eigenvalues and right eigenvectors of a real square matrix; eigenvalues differentiable.

    The eigenvalue tangent is first-order perturbation theory, d lambda_i = (V^-1 dA V)_ii, exact
    for distinct eigenvalues. Eigenvectors get a zero tangent: they only feed the (stop-gradient)
    mode matching. This works on every supported jax; jax.lax.linalg.eig itself refuses any
    derivative when eigenvectors are requested (jax-ml/jax#2748) before jax 0.10.
    """
    return tuple(jax.lax.linalg.eig(a, compute_left_eigenvectors=False))


@_eig.defjvp
def _eig_jvp(primals, tangents):
    (a,), (da,) = primals, tangents
    lam, vec = _eig(a)
    dlam = jnp.diagonal(jnp.linalg.solve(vec, da.astype(vec.dtype) @ vec))
    return (lam, vec), (dlam, jnp.zeros_like(vec))


def modes(vehicle: Vehicle | Model) -> Modes:
    """Undamped and damped modes of one vehicle, sorted by undamped frequency.

    Labels come from the dominant DOF by kinetic-energy share, assigned so that no two modes
    share a label. Each damped eigenvalue pair of the 20-state system is matched to the undamped
    mode whose shape it resembles most (mass-weighted overlap), so the damping ratio of "seat" is
    the seat mode's even when damping reorders frequencies. Frequencies are differentiable;
    use ``jax.vmap`` over a batch of vehicles.

    Arguments:
        vehicle: a single :class:`Vehicle` or its :class:`~ride_jax.Model`.

    Returns:
        :class:`Modes` (NaN for an invalid traced design).

    Raises:
        ValueError: for a concrete design that cannot exist (:func:`ride_jax.design_check`).
    """
    fields = _entry(_modes, vehicle, "modes")
    return Modes(*fields, label_names=layout(vehicle).mode_labels)


@jax.jit
def _modes(vehicle: Vehicle | Model) -> tuple[jax.Array, ...]:
    model = as_model(vehicle)
    mats = model.matrices
    freq, shapes = _undamped_modes(model)
    m = jnp.diag(mats.M)
    label_index, energy = label_modes(m, shapes)

    lam, vec = _eig(model.state_space.A)
    n_dof = m.shape[-1]
    psi = vec[:n_dof, :]  # displacement part of each eigenvector
    # Mass-weighted correlation between undamped shape j and complex shape k.
    num = jnp.abs(shapes.T @ (m[:, None] * psi)) ** 2
    den = jnp.sum(m[:, None] * jnp.abs(psi) ** 2, axis=0)
    overlap = jax.lax.stop_gradient(num / den)  # (10 modes, 20 eigs)
    # Prefer the upper half plane: conjugates carry the same information.
    upper = jnp.imag(lam) >= 0
    score = jnp.where(upper[None, :], overlap, -1.0).T  # (20, 10)
    pick = assign_labels(score)
    lam1 = lam[pick]
    is_real = jnp.abs(jnp.imag(lam1)) <= 1e-9 * jnp.abs(lam1)
    # An overdamped mode has two real eigenvalues: find its partner (next best real overlap).
    real_mask = (jnp.abs(jnp.imag(lam)) <= 1e-9 * jnp.abs(lam))[:, None]
    taken = jnp.zeros((2 * n_dof, n_dof), bool).at[pick, jnp.arange(n_dof)].set(True)
    partner_score = jnp.where(real_mask & ~taken, overlap.T, -1.0)
    lam2 = lam[jnp.argmax(partner_score, axis=0)]
    wn_pair = jnp.abs(lam1)
    zeta_pair = -jnp.real(lam1) / wn_pair
    wn_real = jnp.sqrt(jnp.abs(jnp.real(lam1) * jnp.real(lam2)))
    # Only an overdamped mode's entry is used: a 1 elsewhere keeps an undamped mode's 0 / 0 out
    # (numpy would warn of a division by zero for a value nobody reads).
    zeta_real = -(jnp.real(lam1) + jnp.real(lam2)) / (2 * jnp.where(is_real, wn_real, 1.0))
    damping_ratio = jnp.where(is_real, zeta_real, zeta_pair)
    damped = jnp.where(is_real, 0.0, jnp.abs(jnp.imag(lam1)) / (2 * jnp.pi))
    return freq, damped, damping_ratio, shapes, energy, label_index  # Modes' field order
