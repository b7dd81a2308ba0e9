"""The vehicle as data: :class:`Vehicle` (the paper's 10-DOF car and its validation), its
optional nonlinear suspension parts (``suspension``: bump and rebound stops, damper tables,
semi-active control) and the occupants that can be added to it. Imports only
:mod:`ride_jax._comfort` and the shared checks."""
