"""The vehicle as data: :class:`Vehicle` (the paper's 10-DOF car, its nonlinear parts and
validation) and the occupants that can be added to it. Imports only :mod:`ride_jax._comfort`
and the shared checks."""
