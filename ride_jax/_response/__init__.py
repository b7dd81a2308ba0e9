"""Responses of a vehicle on a road: frequency domain (stationary r.m.s. and PSDs), linear and
nonlinear time domain, tyre lift-off, the seat's transmissibility and SEAT value, whole-body
comfort of the occupants, and the MuJoCo cross-check."""
