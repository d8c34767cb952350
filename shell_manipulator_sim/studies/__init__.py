"""Experiments on the model: the seed's parameter studies (clearance, support stiffness), the seed-fidelity study
and its calibration, and ensembles of chaotic runs. Above model/ and measure/; nothing below imports them."""
