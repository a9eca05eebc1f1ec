"""trajrisk: trajectory prediction (CSP-GAN-LSTM) and predictive collision risk for highway
scenes, from numpy. Units are SI and carried by the names (``_m``, ``_s``, ``_mps``)."""

import os
from typing import Any, Dict, List, Mapping, Optional, Tuple, Union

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
    step_s: float,
    *,
    tolerance_s: float = 1e-3,
) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Continuous time to collision and minimum distance of oriented boxes on sampled
    trajectories.

    ego: [T, 5] (or [C, T, 5] for C candidates), rows (x_m, y_m, heading_rad, length_m,
    width_m) at times 0, step_s, ..., (T-1) step_s; others: [M, T, 5] at the same times.
    Between samples a box moves at constant velocity and turns at a constant rate.

    Returns (ttc_s, min_distance_m), each [M] (or [C, M]): the first instant the boxes touch
    (inf when they do not within (T-1) step_s; at most tolerance_s late) and the smallest box
    distance over the samples (0 when they touch)."""

SceneLike = Union[Mapping[str, Any], str, "os.PathLike[str]"]
ConfigLike = Union[None, Mapping[str, Any], "os.PathLike[str]", str]

class Assessment:
    """The result of ``assess``. Maps are [lateral, a_x, t]; lists and dicts are built on
    each access."""

    @property
    def time_s(self) -> npt.NDArray[np.float64]:
        """Times of the risk grid, s since t0: [n_t]."""
    @property
    def accel_mps2(self) -> npt.NDArray[np.float64]:
        """Longitudinal accelerations of the candidates, m/s^2: [n_a]."""
    @property
    def laterals(self) -> List[str]:
        """Lateral behaviour of each map: "keep", "left", "right"."""
    @property
    def target_y_m(self) -> List[float]:
        """Lane centre each map's candidates end in, m."""
    @property
    def maps(self) -> npt.NDArray[np.float64]:
        """Risk(t) of eq. 21: [lateral, a_x, t]."""
    @property
    def max_risk(self) -> npt.NDArray[np.float64]:
        """max_t Risk(t) per candidate: [lateral, a_x]."""
    @property
    def candidates(self) -> List[Dict[str, Any]]:
        """One dict per candidate, map-major: lateral, target_y_m, accel_mps2, longitudinal,
        max_risk, risk_rise, first_contact_s, first_contact_id, admissible, vehicles (id,
        ttc_s, collides, min_distance_m); with covariances also max_expected_risk,
        expected_max_risk and collision_probability."""
    @property
    def recommended(self) -> Dict[str, Any]:
        """The recommended candidate's dict with index, admissible and reason."""
    @property
    def optional(self) -> List[Dict[str, Any]]:
        """Per lateral behaviour the admissible a_x interval: lateral, accel_min_mps2,
        accel_max_mps2."""
    @property
    def criterion_reference(self) -> Optional[float]:
        """The lowest peak risk of a contact-free candidate, or None."""
    @property
    def in_union(self) -> List[int]:
        """Ids of the vehicles in the union of eq. 21."""
    @property
    def out_of_reach(self) -> List[int]:
        """Ids of the vehicles out of every candidate's reach."""
    @property
    def samples(self) -> int:
        """Draws per vehicle in the uncertainty-aware mode (0 in the mean mode)."""
    @property
    def expected_maps(self) -> Optional[npt.NDArray[np.float64]]:
        """E[Risk(t)] over the draws, [lateral, a_x, t]; None in the mean mode."""

def assess(
    scene: SceneLike,
    config: ConfigLike = None,
    *,
    covariances: Optional[Mapping[int, npt.ArrayLike]] = None,
    samples: int = 100,
    seed: int = 0,
) -> Assessment:
    """Assesses every ego candidate of a scene (paper section V).

    scene: a dict in the scene-JSON schema of ``trajrisk risk`` (numpy arrays allowed where
    it has lists), a JSON string, or a path to a scene file. config: None (Table IV), a dict
    of the [risk] table, or a path to a TOML run configuration. covariances: {vehicle id:
    [S, 3] (sigma_x_m, sigma_y_m, rho) per predicted point, or [S, 4] with a Student t's
    degrees of freedom last (finite, >= 1)} for the uncertainty-aware mode,
    ``samples`` draws per listed vehicle, seeded by ``seed``. A scene's ``others[].modes``
    (probability, predicted path, optional per-point covariance) are weighed by their
    probabilities, and drawn ``samples`` times per vehicle when they carry a covariance. Every
    candidate dict carries ``collision_probability`` (over modes and draws; 0 or 1 without
    either) and ``collision_probability_ahead``."""

def replay(
    inputs: Union["PathLike", List["PathLike"]],
    format: str = "commonroad",
    *,
    run: Optional["PathLike"] = None,
    config: Optional["PathLike"] = None,
    every_s: float = 3.0,
    samples: int = 100,
    seed: int = 7,
    progress: bool = True,
) -> Dict[str, Any]:
    """Replays recordings as ``trajrisk replay`` does: every ego every ``every_s`` seconds is
    assessed with the model's predictions and draws, and the recommended candidate is checked
    against the other vehicles' recorded futures, beside the engine fed constant velocity.
    Returns {"summary": {...}, "scenes": [...]}, the command's --json object."""

PathLike = Union[str, "os.PathLike[str]"]

class Recording:
    """A recording in the road frame (x along the driving direction, y to the left, m; box
    centres) as the readers give it."""

    @property
    def recording_id(self) -> int: ...
    @property
    def frame_rate_hz(self) -> float: ...
    @property
    def files(self) -> List[str]: ...
    @property
    def lane_centres_y_m(self) -> List[List[float]]:
        """Per carriageway, the lane centres (index 0 = leftmost lane), m."""
    @property
    def markings_y_m(self) -> List[List[float]]:
        """Per carriageway, the lane markings from left to right, m."""
    @property
    def tracks(self) -> List[Dict[str, Any]]:
        """One dict per track: track_id, carriageway, length_m, width_m, and arrays frame,
        t_s, x_m, y_m, vx_mps, vy_mps, ax_mps2, ay_mps2, lane."""
    def __len__(self) -> int: ...

def read_recording(
    path: Union[PathLike, List[PathLike]],
    format: str = "highd",
    *,
    config: ConfigLike = None,
    recording: Optional[int] = None,
) -> Recording:
    """Reads one recording ("highd", "ngsim" or "commonroad") as ``trajrisk assess`` does."""

def prepare(
    inputs: Union[PathLike, List[PathLike]],
    out: PathLike,
    config: ConfigLike = None,
    *,
    format: str = "highd",
    progress: bool = True,
) -> Dict[str, Any]:
    """``trajrisk prepare``: writes the sample cache ``out``; returns the summary."""

def load_cache(dir: PathLike) -> Dict[str, Any]:
    """The cache's arrays, memory-mapped read-only (numpy.memmap), and "manifest"."""

class Predictor:
    """A trained CSP-GAN-LSTM; run_dir None: the shipped model."""

    def __init__(self, run_dir: Optional[PathLike] = None, *, max_batch: int = 256) -> None: ...
    @property
    def run_dir(self) -> str: ...
    @property
    def protocol(self) -> Dict[str, Any]:
        """step_s, history_len (t0 included), future_len."""
    @property
    def dof(self) -> npt.NDArray[np.float64]:
        """[F] degrees of freedom of each step's law: a Student t's where the run is calibrated
        to one (predict's sigmas are then its scales), inf where the step is Gaussian."""
    def predict(
        self,
        ov_hist: npt.ArrayLike,
        sv_hist: npt.ArrayLike,
        sv_mask: npt.ArrayLike,
        sv_hist_valid: npt.ArrayLike,
    ) -> npt.NDArray[np.float64]:
        """[N, F, 5] (mu_x_m, mu_y_m, sigma_x_m, sigma_y_m, rho) in each target's frame at t0,
        from arrays in the cache layout; with manoeuvre modes, the most probable mode."""
    def predict_modes(
        self,
        ov_hist: npt.ArrayLike,
        sv_hist: npt.ArrayLike,
        sv_mask: npt.ArrayLike,
        sv_hist_valid: npt.ArrayLike,
    ) -> Dict[str, Any]:
        """Every manoeuvre mode (same arguments as predict): "probability" [N, M], "mu_m"
        [N, M, F, 2], "sigma_m" [N, M, F, 2], "rho" [N, M, F], "dof" [N, M, F] (inf where a
        step is Gaussian), "manoeuvres" (M names, "keep/normal", ...); one mode "all" of
        probability 1 for a model without modes."""
    def predict_scene(self, recording: Recording, ego_id: int, frame: int) -> Dict[str, Any]:
        """Every vehicle around the ego predicted as ``trajrisk assess`` does: "scene" (for
        assess; with a model of modes each vehicle carries its "modes", each with its
        probability, path and per-step law), "covariances" ({id: [F, 3]}, or [F, 4] with a
        Student t's dof last; only the vehicles without modes), "predictions" ({id: [F, 5] road
        frame; the most probable mode}), "frame", "ego_id"."""

def screen_to_parquet(
    inputs: Union[str, "os.PathLike[str]", List[Union[str, "os.PathLike[str]"]]],
    out: Union[str, "os.PathLike[str]"],
    *,
    format: str = "highd",
    every_s: float = 1.0,
    predict: bool = True,
    run: Optional[Union[str, "os.PathLike[str]"]] = None,
    config: Optional[Union[str, "os.PathLike[str]"]] = None,
    first_recording_id: Optional[int] = None,
    progress: bool = False,
) -> Dict[str, Any]:
    """Screens recordings into a Parquet file as ``trajrisk screen --out`` does (written
    atomically); returns the totals (the ``summary`` of ``trajrisk screen --json``)."""

def screen_recordings(
    inputs: Union[str, "os.PathLike[str]", List[Union[str, "os.PathLike[str]"]]],
    *,
    format: str = "highd",
) -> List[List[str]]:
    """The recordings under ``inputs``, each as the list of its files, in reading order."""

def screen_columns() -> List[Dict[str, Any]]:
    """The screening table's columns: name, type, nullable, unit, definition."""

def screen(
    inputs: Union[str, "os.PathLike[str]", List[Union[str, "os.PathLike[str]"]]],
    format: str = "highd",
    every_s: float = 1.0,
    predict: bool = True,
    run: Optional[Union[str, "os.PathLike[str]"]] = None,
    *,
    config: Optional[Union[str, "os.PathLike[str]"]] = None,
    progress: bool = False,
) -> Any:
    """The screening table as a ``pyarrow.Table`` (needs pyarrow)."""
