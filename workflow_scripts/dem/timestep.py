"""The DEM's stable time step (no workflow imports: the config validation uses it too)."""
import math

import numpy as np


def rayleigh_timestep(radius, density, youngs_modulus, poisson_ratio):
    """Rayleigh time step dt_R = pi r sqrt(rho/G) / (0.1631 nu + 0.8766), G = E/(2(1+nu)) [s].

    docs/method.md §2; vectorised over numpy arrays.
    """
    shear = np.asarray(youngs_modulus) / (2.0 * (1.0 + np.asarray(poisson_ratio)))
    return math.pi * np.asarray(radius) * np.sqrt(np.asarray(density) / shear) / (
        0.1631 * np.asarray(poisson_ratio) + 0.8766)
