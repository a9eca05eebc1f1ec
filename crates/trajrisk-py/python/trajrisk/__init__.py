"""trajrisk: trajectory prediction (CSP-GAN-LSTM) and predictive collision risk for highway
scenes, from numpy. Units are SI and carried by the names (``_m``, ``_s``, ``_mps``).

The functions and classes are those of the compiled module ``trajrisk._native``; ``screen``
(a ``pyarrow.Table``) and the ``trajrisk.dask`` module are written in Python on top of it.
"""

import os as _os
import tempfile as _tempfile

from trajrisk import _native
from trajrisk._native import *  # noqa: F401,F403 (the compiled functions and classes)
from trajrisk._native import __version__  # noqa: F401

__all__ = [name for name in dir(_native) if not name.startswith("_")] + ["screen"]


def screen(inputs, format="highd", every_s=1.0, predict=True, run=None, *, config=None,
           progress=False):
    """Screens recordings as ``trajrisk screen`` does and returns the table as a
    ``pyarrow.Table``: one row per vehicle per screened instant, the columns of
    ``screen_columns()`` (units and definitions also in each field's metadata), nulls where
    a value does not exist.

    inputs: a recording's file or a directory, or a list of them; format: "highd", "ngsim"
    or "commonroad"; every_s: seconds between screened instants (0: every frame); predict:
    the predictive columns (risk_max, p_contact, risk_best, the recommendation); run: a
    trained run directory (default: the shipped model for the input's kind of traffic);
    config: a TOML run configuration; progress: draw the progress bar on stderr.

    Needs pyarrow (``pip install pyarrow``); ``screen_to_parquet`` writes the same table to
    a file without it.
    """
    try:
        import pyarrow.parquet as pq
    except ImportError as e:
        raise ImportError(
            "trajrisk.screen returns a pyarrow.Table and needs pyarrow, which is not "
            "installed: pip install pyarrow (or write the table with "
            "trajrisk.screen_to_parquet(inputs, out))"
        ) from e
    with _tempfile.TemporaryDirectory(prefix="trajrisk-screen-") as d:
        path = _os.path.join(d, "screen.parquet")
        screen_to_parquet(inputs, path, format=format, every_s=every_s,  # noqa: F405
                          predict=predict, run=run, config=config, progress=progress)
        # Read whole into memory (no memory map) before the directory goes.
        return pq.read_table(path, memory_map=False)
