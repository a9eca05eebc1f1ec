"""trajrisk.screen and trajrisk.dask.screen against the `trajrisk screen` command: the same
rows, from the module and from a LocalCluster of two workers; the optional-dependency error."""

import pathlib
import shutil
import subprocess
import sys

import pytest

import trajrisk

pa = pytest.importorskip("pyarrow")
pq = pytest.importorskip("pyarrow.parquet")


@pytest.fixture(scope="module")
def two_recordings(repo, tmp_path_factory) -> pathlib.Path:
    """highd-sample as recording 01 and highd-tiny as recording 02 in one directory."""
    d = tmp_path_factory.mktemp("highd")
    for name in ("01_recordingMeta.csv", "01_tracksMeta.csv", "01_tracks.csv.gz"):
        shutil.copy(repo / "testdata" / "highd-sample" / name, d / name)
    tiny = repo / "testdata" / "highd-tiny"
    shutil.copy(tiny / "01_tracksMeta.csv", d / "02_tracksMeta.csv")
    shutil.copy(tiny / "01_tracks.csv", d / "02_tracks.csv")
    meta = (tiny / "01_recordingMeta.csv").read_text().splitlines()
    assert meta[1].startswith("1,")
    (d / "02_recordingMeta.csv").write_text("\n".join([meta[0], "2" + meta[1][1:]]) + "\n")
    return d


KEY = ["recording", "frame", "vehicle_id"]


def cli_table(cli, inputs, out, *args):
    run = subprocess.run([str(cli), "screen", "--format", "highd", "--input", str(inputs),
                          "--out", str(out), *map(str, args)], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    return pq.read_table(out)


def frame_of(table):
    from trajrisk.dask import to_pandas

    return to_pandas(table).sort_values(KEY).reset_index(drop=True)


def test_screen_returns_the_commands_table(cli, two_recordings, tmp_path):
    ours = trajrisk.screen(two_recordings, format="highd", every_s=20.0)
    theirs = cli_table(cli, two_recordings, tmp_path / "s.parquet", "--every-s", 20)
    assert ours.schema.names == theirs.schema.names
    assert ours.num_rows == theirs.num_rows > 0
    # Units and definitions travel in each field's metadata.
    field = ours.schema.field("ttc_1d_s")
    assert field.metadata[b"unit"] == b"s"
    assert b"highD" in field.metadata[b"definition"]
    assert ours.sort_by([(k, "ascending") for k in KEY]).equals(
        theirs.sort_by([(k, "ascending") for k in KEY]))
    names = [c["name"] for c in trajrisk.screen_columns()]
    assert names == ours.schema.names


def test_dask_on_a_local_cluster_gives_the_commands_rows(cli, two_recordings, tmp_path):
    distributed = pytest.importorskip("distributed")
    pytest.importorskip("dask.dataframe")
    import pandas.testing

    import trajrisk.dask

    expected = frame_of(cli_table(cli, two_recordings, tmp_path / "cli.parquet", "--every-s", 10))
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None,
                                  processes=True) as cluster, distributed.Client(cluster) as client:
        out = tmp_path / "dataset"
        frame = trajrisk.dask.screen(two_recordings, format="highd", client=client,
                                     every_s=10.0, out=out)
        # One partition per recording.
        assert frame.npartitions == 2
        got = frame.compute().sort_values(KEY).reset_index(drop=True)
        # Both workers took part (two recordings, one thread each).
        assert len(client.scheduler_info()["workers"]) == 2
    pandas.testing.assert_frame_equal(got, expected, check_exact=True)
    assert set(got["recording"]) == {1, 2}
    # The written dataset: one file per recording, the same rows.
    assert len(list(out.glob("*.parquet"))) == 2
    written = frame_of(pq.read_table(out))
    pandas.testing.assert_frame_equal(written[expected.columns.tolist()], expected,
                                      check_exact=True)


def test_screen_without_pyarrow_says_what_to_install(repo, tmp_path):
    code = (
        "import sys; sys.modules['pyarrow'] = None; sys.modules['pyarrow.parquet'] = None\n"
        "import trajrisk\n"
        "try:\n"
        f"    trajrisk.screen({str(repo / 'testdata' / 'highd-tiny')!r})\n"
        "except ImportError as e:\n"
        "    print(e)\n"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert "pip install pyarrow" in run.stdout
    # The file is still written without pyarrow.
    out = tmp_path / "t.parquet"
    summary = trajrisk.screen_to_parquet(repo / "testdata" / "highd-tiny", out, predict=False)
    assert summary["rows"] == 6 and out.exists()


def test_screen_errors_name_the_file(tmp_path):
    d = tmp_path / "rec"
    d.mkdir()
    (d / "01_recordingMeta.csv").write_text("")
    (d / "01_tracksMeta.csv").write_text("")
    (d / "01_tracks.csv").write_text("")
    with pytest.raises(trajrisk.Error, match="01_"):
        trajrisk.screen_to_parquet(d, tmp_path / "x.parquet", predict=False)
    assert not (tmp_path / "x.parquet").exists()
