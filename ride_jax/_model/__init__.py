"""The linear model of a vehicle: assembly of mass, damping and stiffness matrices, output rows
and static equilibrium, and the modes."""
