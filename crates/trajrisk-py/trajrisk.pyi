"""trajrisk: trajectory prediction (CSP-GAN-LSTM) and predictive collision risk for highway
scenes, from numpy. Units are SI and carried by the names (``_m``, ``_s``, ``_mps``)."""

from typing import Optional, Tuple

import numpy as np
import numpy.typing as npt

__version__: str

class Error(Exception):
    """An error of trajrisk: a bad data file, scene, configuration or model directory. The
    message is the one the ``trajrisk`` command prints."""

def set_num_threads(n: Optional[int]) -> None:
    """Threads per call: None shares rayon's pool of one thread per core (or
    RAYON_NUM_THREADS) between all callers; n >= 1 gives each calling Python thread its own
    pool of n threads, so calls from several Python threads run side by side."""

def get_num_threads() -> int:
    """The threads one call uses."""

def ttc(
    ego: npt.ArrayLike,
    others: npt.ArrayLike,
    dt_s: float,
    *,
    tolerance_s: float = 1e-3,
) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Continuous time to collision and minimum distance of oriented boxes on sampled
    trajectories.

    ego: [T, 5] (or [C, T, 5] for C candidates), rows (x_m, y_m, heading_rad, length_m,
    width_m) at times 0, dt_s, ..., (T-1) dt_s; others: [M, T, 5] at the same times.
    Between samples a box moves at constant velocity and turns at a constant rate.

    Returns (ttc_s, min_distance_m), each [M] (or [C, M]): the first instant the boxes touch
    (inf when they do not within (T-1) dt_s; at most tolerance_s late) and the smallest box
    distance over the samples (0 when they touch)."""
