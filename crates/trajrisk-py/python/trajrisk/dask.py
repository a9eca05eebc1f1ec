"""Screening many recordings on a Dask cluster: ``trajrisk.dask.screen`` returns a Dask
DataFrame with one partition per recording (a highD recording, an NGSIM or CommonRoad file),
each screened by ``trajrisk.screen`` on a worker of a ``dask.distributed`` cluster: a
``LocalCluster`` on this machine by default, or any ``Client`` or scheduler address.

Needs ``dask[dataframe,distributed]``, ``pandas`` and ``pyarrow``
(``pip install 'dask[dataframe,distributed]' pandas pyarrow``).
"""

import trajrisk

_DEFAULT_CLIENT = None


def _require():
    try:
        import dask.dataframe  # noqa: F401
        import distributed  # noqa: F401
        import pandas  # noqa: F401
        import pyarrow  # noqa: F401
    except ImportError as e:
        raise ImportError(
            f"trajrisk.dask needs dask[dataframe,distributed], pandas and pyarrow ({e.name} "
            "is missing): pip install 'dask[dataframe,distributed]' pandas pyarrow"
        ) from e


def _pandas_types():
    """Arrow type -> pandas dtype: nullable integers, floats and strings, so that nulls stay
    nulls (pandas' defaults would turn a nullable int64 column into floats)."""
    import pandas as pd
    import pyarrow as pa

    return {
        pa.int64(): pd.Int64Dtype(),
        pa.int16(): pd.Int16Dtype(),
        pa.float64(): pd.Float64Dtype(),
        pa.string(): pd.StringDtype(),
    }.get


def to_pandas(table):
    """A screening table (``pyarrow.Table``) as the pandas DataFrame of a partition."""
    return table.to_pandas(types_mapper=_pandas_types())


def _meta():
    """An empty partition: the columns and dtypes of every partition."""
    import pyarrow as pa

    types = {"int64": pa.int64(), "int16": pa.int16(), "float64": pa.float64(),
             "utf8": pa.string()}
    schema = pa.schema([(c["name"], types[c["type"]]) for c in trajrisk.screen_columns()])
    return to_pandas(schema.empty_table())


def _screen_partition(files, format, every_s, predict, run, config, first_recording_id,
                      threads):
    """One recording screened on a worker (``threads`` per task: the cluster's workers, not
    each task, are the parallelism)."""
    import tempfile
    import os

    import pyarrow.parquet as pq

    trajrisk.set_num_threads(threads)
    with tempfile.TemporaryDirectory(prefix="trajrisk-screen-") as d:
        path = os.path.join(d, "part.parquet")
        trajrisk.screen_to_parquet(files, path, format=format, every_s=every_s,
                                   predict=predict, run=run, config=config,
                                   first_recording_id=first_recording_id)
        return to_pandas(pq.read_table(path, memory_map=False))


def _client(client):
    """The client to compute on: the given one, one connected to an address, or a
    ``LocalCluster`` started on first use and kept for later calls."""
    global _DEFAULT_CLIENT
    from distributed import Client, LocalCluster

    if client is None:
        if _DEFAULT_CLIENT is None or _DEFAULT_CLIENT.status != "running":
            _DEFAULT_CLIENT = Client(LocalCluster())
        return _DEFAULT_CLIENT
    if isinstance(client, str):
        return Client(client)
    return client


def screen(paths, format="highd", client=None, every_s=1.0, predict=True, run=None, out=None,
           *, config=None, threads_per_task=1):
    """Screens every recording under ``paths`` on a Dask cluster and returns a Dask DataFrame
    with one partition per recording, already computing there (persisted on the cluster:
    ``.compute()`` gathers it, ``.to_parquet`` or other Dask operations run on the workers).
    Rows and columns are those of ``trajrisk screen`` over the same inputs.

    paths: a recording's file or a directory, or a list of them; format: "highd", "ngsim"
    or "commonroad"; client: None (a ``LocalCluster`` on this machine, started once and kept),
    a ``distributed.Client`` or a scheduler address ("tcp://host:8786"); every_s, predict,
    run, config: as ``trajrisk.screen`` (run and config paths must be readable on the
    workers, as the recordings must); out: a directory to write the table to as a Parquet
    dataset, one file per recording (``part.N.parquet``, N the partition), read back whole
    by ``pyarrow.parquet.read_table(out)`` or ``dask.dataframe.read_parquet(out)``;
    threads_per_task: threads each recording is screened with on its worker.

    Each worker needs trajrisk installed. NGSIM and CommonRoad recordings are numbered as a
    screening of the whole list numbers them (from 1, in input order), counting one recording
    per file (an NGSIM CSV export holding several gets ids that may repeat a later file's).
    """
    _require()
    import dask
    import dask.dataframe as dd

    parts = trajrisk.screen_recordings(paths, format=format)
    if not parts:
        raise trajrisk.Error(f"no {format} recording under {paths!r}")
    c = _client(client)
    numbered = format in ("ngsim", "commonroad")
    tasks = [
        dask.delayed(_screen_partition)(
            [str(f) for f in files], format, every_s, predict,
            None if run is None else str(run), None if config is None else str(config),
            (k + 1) if numbered else None, threads_per_task,
            dask_key_name=f"trajrisk-screen-{k}-{dask.base.tokenize(files, format, every_s, predict, run, config)}",
        )
        for k, files in enumerate(parts)
    ]
    frame = dd.from_delayed(tasks, meta=_meta(), verify_meta=False)
    frame = c.persist(frame)
    if out is not None:
        c.compute(frame.to_parquet(str(out), write_index=False, compute=False)).result()
    return frame
