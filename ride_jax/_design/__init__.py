"""Design studies: the vocabulary of parameters and operating conditions, design problems and
their constraints, the optimiser, and batch evaluation of many designs over devices."""
