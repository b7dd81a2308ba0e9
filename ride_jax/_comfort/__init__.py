"""ISO 2631-1 on signals and spectra: frequency weightings, signal metrics (a_w, VDV, MTVV, MSDV,
crest factor), comfort bands and exposure. Knows nothing of vehicles; every layer above uses it."""
