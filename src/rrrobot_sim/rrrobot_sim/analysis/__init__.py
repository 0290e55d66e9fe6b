"""Controllability analysis of the models (paper Sec. 2.2): brackets, filtration, shape space."""
