"""Priority solvers: the iTaSC WDLS solver (and, later, QP solvers)."""
