"""SymPy derivations of the models' equations of motion, used by tools/ and by rrrobot_sim.analysis."""
