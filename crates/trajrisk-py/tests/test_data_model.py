"""read_recording, prepare, load_cache and Predictor against the command on the embedded
highD-format sample (testdata/highd-sample): the same summary, the same scores (1e-6), the
same scene assessment."""

import json
import math
import subprocess

import numpy as np
import pytest

import trajrisk
from conftest import cli_error

SAMPLE = "testdata/highd-sample"


def cli_json(cli, *args, cwd=None):
    run = subprocess.run([str(cli), *map(str, args)], capture_output=True, text=True, cwd=cwd)
    assert run.returncode == 0, run.stderr
    return json.loads(run.stdout)


@pytest.fixture(scope="module")
def recording(repo):
    return trajrisk.read_recording(repo / SAMPLE, "highd")


@pytest.fixture(scope="module")
def cache(repo, tmp_path_factory):
    out = tmp_path_factory.mktemp("cache") / "sample"
    summary = trajrisk.prepare(repo / SAMPLE, out, progress=False)
    return out, summary


def test_recording_tracks_are_consistent_kinematics(recording):
    assert recording.frame_rate_hz == 25.0
    assert len(recording) > 50
    lanes = recording.lane_centres_y_m
    assert lanes and all(len(c) >= 2 for c in lanes)
    for t in recording.tracks[:40]:
        n = len(t["frame"])
        for key in ("t_s", "x_m", "y_m", "vx_mps", "vy_mps", "ax_mps2", "ay_mps2", "lane"):
            assert t[key].shape == (n,)
        np.testing.assert_allclose(t["t_s"], t["frame"] / 25.0)
        assert np.all(np.diff(t["frame"]) == 1)
        assert t["length_m"] > 0 and t["width_m"] > 0
        # The road frame runs along the driving direction: vehicles move forward, and the
        # velocity is the derivative of the position (central differences, to the noise of
        # a 25 Hz record).
        if n > 10:
            assert np.all(t["vx_mps"] > 0)
            dxdt = (t["x_m"][2:] - t["x_m"][:-2]) * 12.5
            assert np.median(np.abs(dxdt - t["vx_mps"][1:-1])) < 0.5
        # Every lane index names a lane of the track's carriageway.
        assert t["lane"].min() >= 0 and t["lane"].max() < len(lanes[t["carriageway"]])


def test_prepare_gives_the_command_s_summary(repo, cli, cache, tmp_path):
    out, summary = cache
    cli_summary = cli_json(cli, "prepare", "--format", "highd", "--input", repo / SAMPLE, "--out",
                           tmp_path / "cli-cache", "--json")
    cli_summary.pop("elapsed_s")
    for s in (cli_summary, summary):
        s.pop("out")
        for r in s["recordings"]:
            r.pop("files")
    assert summary == cli_summary
    assert summary["windows"]["train"] > 0 and summary["windows"]["test"] > 0


def test_load_cache_maps_the_arrays_of_the_manifest(cache):
    out, summary = cache
    c = trajrisk.load_cache(out)
    m = c["manifest"]
    n = sum(summary["windows"].values())
    assert m["samples"] == n and (m["history_len"], m["future_len"]) == (16, 25)
    assert c["ov_hist"].shape == (n, 16, 6) and c["ov_hist"].dtype == np.float32
    assert c["sv_hist"].shape == (n, 11, 16, 12)
    assert c["sv_mask"].shape == (n, 11) and c["sv_hist_valid"].shape == (n, 11, 16)
    assert c["fut"].shape == (n, 25, 2) and c["split"].dtype == np.uint8
    assert isinstance(c["ov_hist"], np.memmap)
    # Positions are relative to the OV at t0 (the README's invariant).
    assert np.all(c["ov_hist"][:, -1, :2] == 0.0)
    assert np.bincount(c["split"], minlength=3).tolist() == [
        summary["windows"]["train"], summary["windows"]["val"], summary["windows"]["test"]]


def rmse_by_second(pred, fut, step_s=0.2):
    d2 = ((pred[:, :, :2] - fut) ** 2).sum(-1)
    return [math.sqrt(d2[:, int(round(s / step_s)) - 1].mean()) for s in (1, 2, 3, 4, 5)]


def test_predictions_score_as_the_command_s_eval(repo, cli, cache):
    out, _ = cache
    p = trajrisk.Predictor()
    c = trajrisk.load_cache(out)
    test = np.nonzero(c["split"] == 2)[0]
    pred = p.predict(c["ov_hist"][test], c["sv_hist"][test], c["sv_mask"][test],
                     c["sv_hist_valid"][test])
    assert pred.shape == (len(test), 25, 5) and pred.dtype == np.float64
    assert np.all(pred[:, :, 2:4] > 0) and np.all(np.abs(pred[:, :, 4]) < 1)
    ours = rmse_by_second(pred, c["fut"][test].astype(np.float64))
    theirs = cli_json(cli, "eval", "--run", repo / "models" / "csp-gan-lstm-highd-sim",
                      "--data", out, "--json")
    assert theirs["samples"] == len(test)
    np.testing.assert_allclose(ours, theirs["rmse_m"], rtol=0, atol=1e-6)
    # The shipped model's law is a bivariate Student t per step: its NLL and the coverage of
    # its ellipses of mass 0.393 / 0.865, from the t's textbook density and radius law here,
    # equal the command's (for a model of modes the command scores the mixture: see
    # test_predict_modes_is_a_mixture_whose_most_probable_mode_is_predict).
    if theirs.get("modes"):
        return
    nu = p.dof
    assert nu.shape == (25,) and np.all(np.isfinite(nu)) and np.all(nu >= 1)
    fut = c["fut"][test].astype(np.float64)
    mx, my, sx, sy, rho = (pred[:, :, i] for i in range(5))
    zx, zy = (fut[:, :, 0] - mx) / sx, (fut[:, :, 1] - my) / sy
    d2 = (zx * zx - 2 * rho * zx * zy + zy * zy) / (1 - rho * rho)
    nll = (np.log(2 * np.pi) + np.log(sx) + np.log(sy) + 0.5 * np.log(1 - rho * rho)
           + (nu / 2 + 1) * np.log1p(d2 / nu))
    steps = [4, 9, 14, 19, 24]
    np.testing.assert_allclose(nll.mean(0)[steps], theirs["nll"], rtol=0, atol=1e-6)
    for mass, key in ((1 - math.exp(-0.5), "coverage_1sigma"), (1 - math.exp(-2), "coverage_2sigma")):
        radius = nu * ((1 - mass) ** (-2 / nu) - 1)
        np.testing.assert_allclose((d2 <= radius).mean(0)[steps], theirs[key], rtol=0, atol=1e-9)


def test_predict_modes_is_a_mixture_whose_most_probable_mode_is_predict(repo, cli, cache):
    out, _ = cache
    p = trajrisk.Predictor()
    c = trajrisk.load_cache(out)
    idx = np.nonzero(c["split"] == 2)[0]
    args = (c["ov_hist"][idx], c["sv_hist"][idx], c["sv_mask"][idx], c["sv_hist_valid"][idx])
    modes = p.predict_modes(*args)
    n, m = len(idx), len(modes["manoeuvres"])
    assert modes["probability"].shape == (n, m)
    assert modes["mu_m"].shape == modes["sigma_m"].shape == (n, m, 25, 2)
    assert modes["rho"].shape == modes["dof"].shape == (n, m, 25)
    np.testing.assert_allclose(modes["probability"].sum(1), 1.0, atol=1e-6)
    assert np.all(modes["sigma_m"] > 0) and np.all(np.abs(modes["rho"]) < 1)
    best = modes["probability"].argmax(1)
    rows = np.arange(n)
    pred = p.predict(*args)
    np.testing.assert_array_equal(pred[:, :, :2], modes["mu_m"][rows, best])
    np.testing.assert_array_equal(pred[:, :, 2:4], modes["sigma_m"][rows, best])
    if m == 1:
        assert modes["manoeuvres"] == ["all"]
        return
    assert modes["manoeuvres"][:3] == ["keep/normal", "left/normal", "right/normal"]
    # The command's NLL is the mixture's: sum over the modes of p_m times each mode's t density.
    theirs = cli_json(cli, "eval", "--run", repo / "models" / "csp-gan-lstm-highd-sim",
                      "--data", out, "--json")
    assert theirs["modes"] == m
    fut = c["fut"][idx].astype(np.float64)[:, None]
    mu, sd, rho, nu = modes["mu_m"], modes["sigma_m"], modes["rho"], modes["dof"]
    zx, zy = (fut[..., 0] - mu[..., 0]) / sd[..., 0], (fut[..., 1] - mu[..., 1]) / sd[..., 1]
    d2 = (zx * zx - 2 * rho * zx * zy + zy * zy) / (1 - rho * rho)
    log_f = -(np.log(2 * np.pi) + np.log(sd[..., 0]) + np.log(sd[..., 1])
              + 0.5 * np.log(1 - rho * rho) + (nu / 2 + 1) * np.log1p(d2 / nu))
    density = (modes["probability"][..., None] * np.exp(log_f)).sum(1)
    steps = [4, 9, 14, 19, 24]
    np.testing.assert_allclose(-np.log(density).mean(0)[steps], theirs["nll"], rtol=1e-6)


def test_predict_scene_and_assess_equal_the_command_s_assess(repo, cli, recording, tmp_path):
    scenes = cli_json(cli, "scenes", "--format", "highd", "--input", repo / SAMPLE, "--kind",
                      "cut-in", "--json")["scenes"]
    assert scenes, "the sample has a cut-in scene"
    s = scenes[0]
    k, seed = 20, 7
    theirs = cli_json(cli, "assess", "--format", "highd", "--input", repo / SAMPLE, "--ego",
                      s["ego_id"], "--frame", s["frame"], "--samples", k, "--seed", seed,
                      "--out", tmp_path, "--json")
    p = trajrisk.Predictor()
    ps = p.predict_scene(recording, s["ego_id"], s["frame"])
    # Predictions: the largest errors against the recorded truth, per vehicle, as the
    # command reports them.
    tracks = {}
    for t in recording.tracks:
        tracks.setdefault(t["track_id"], []).append(t)
    step = 5  # 0.2 s at 25 Hz
    by_id = {v["id"]: v for v in theirs["vehicles"]}
    assert sorted(by_id) == sorted(v["id"] for v in ps["scene"]["others"])
    # The shipped model predicts manoeuvre modes: every predicted vehicle carries them in the
    # scene (each with its law), and only the others have a covariance.
    with_modes = {v["id"] for v in ps["scene"]["others"] if v.get("modes")}
    assert with_modes == set(ps["predictions"]) and not set(ps["covariances"]) & with_modes
    for vid, cov in ps["covariances"].items():
        # sigma_x, sigma_y, rho as in "predictions", and the Student t's dof last.
        assert cov.shape == (25, 4)
        np.testing.assert_array_equal(cov[:, :3], ps["predictions"][vid][:, 2:])
        np.testing.assert_array_equal(cov[:, 3], p.dof)
    for vid, pred in ps["predictions"].items():
        assert pred.shape == (25, 5)
        errs = []
        for j in range(25):
            f = s["frame"] + (j + 1) * step
            for t in tracks[vid]:
                if t["frame"][0] <= f <= t["frame"][-1]:
                    i = f - t["frame"][0]
                    errs.append((abs(pred[j, 0] - t["x_m"][i]), abs(pred[j, 1] - t["y_m"][i])))
        if errs:
            assert max(e[0] for e in errs) == pytest.approx(by_id[vid]["max_long_error_m"], abs=1e-6)
            assert max(e[1] for e in errs) == pytest.approx(by_id[vid]["max_lat_error_m"], abs=1e-6)
        assert by_id[vid]["predicted_by"] == "model"
    # The risk of the same scene, mean and uncertainty-aware mode with the same draws.
    r = trajrisk.assess(ps["scene"], covariances=ps["covariances"], samples=k, seed=seed)
    risk = theirs["risk"]
    assert r.samples == risk["samples"] == k
    assert len(r.candidates) == len(risk["candidates"])
    for ours, cand in zip(r.candidates, risk["candidates"]):
        for key, value in cand.items():
            if key in ours and isinstance(value, float):
                assert ours[key] == pytest.approx(value, abs=1e-9), key
            elif key in ours:
                assert ours[key] == value, key
    assert r.recommended["lateral"] == risk["recommended"]["lateral"]
    assert r.recommended["accel_mps2"] == pytest.approx(risk["recommended"]["accel_mps2"], abs=1e-9)


def test_data_errors_are_the_command_s(repo, cli, tmp_path):
    with pytest.raises(FileNotFoundError) as info:
        trajrisk.read_recording(tmp_path / "none", "highd")
    assert str(info.value) == cli_error(cli, "assess", "--format", "highd", "--input",
                                        tmp_path / "none", "--ego", 1, "--frame", 1)
    with pytest.raises(ValueError, match='format = "csv"'):
        trajrisk.read_recording(repo / SAMPLE, "csv")
    with pytest.raises(ValueError, match="config: no_such: unknown field `no_such`"):
        trajrisk.read_recording(repo / SAMPLE, config={"no_such": 1})
    with pytest.raises(FileNotFoundError) as info:
        trajrisk.load_cache(tmp_path)
    assert str(info.value) == cli_error(cli, "baseline", "--data", tmp_path, "--model", "cv")
    # A recording with a broken tracks file: the error names the file, line and field, as
    # the command's does.
    broken = tmp_path / "broken"
    broken.mkdir()
    for name in ("01_recordingMeta.csv", "01_tracksMeta.csv"):
        (broken / name).write_bytes((repo / SAMPLE / name).read_bytes())
    (broken / "01_tracks.csv").write_text("frame,id,x\n1,2,oops\n")
    with pytest.raises(trajrisk.Error) as info:
        trajrisk.prepare(broken, tmp_path / "out", progress=False)
    assert str(info.value) == cli_error(cli, "prepare", "--format", "highd", "--input", broken,
                                        "--out", tmp_path / "out")
    assert "01_tracks.csv" in str(info.value)


def test_predictor_errors(repo, tmp_path, recording):
    with pytest.raises(trajrisk.Error, match="does not exist"):
        trajrisk.Predictor(tmp_path / "no-run")
    p = trajrisk.Predictor()
    assert p.protocol == {"step_s": pytest.approx(0.2), "history_len": 16, "future_len": 25}
    with pytest.raises(ValueError, match=r"ov_hist: expected shape \[N, 16, 6\]"):
        p.predict(np.zeros((2, 15, 6)), np.zeros((2, 11, 16, 12)), np.zeros((2, 11)),
                  np.zeros((2, 11, 16)))
    with pytest.raises(ValueError, match=r"sv_mask: expected shape \[2, 11\]"):
        p.predict(np.zeros((2, 16, 6)), np.zeros((2, 11, 16, 12)), np.zeros((3, 11)),
                  np.zeros((2, 11, 16)))
    nan = np.zeros((2, 16, 6))
    nan[1, 3, 4] = np.nan
    with pytest.raises(ValueError, match=r"ov_hist: NaN at index \(1, 3, 4\)"):
        p.predict(nan, np.zeros((2, 11, 16, 12)), np.zeros((2, 11)), np.zeros((2, 11, 16)))
    # A float64 beyond float32's range is refused by its value, without numpy's overflow
    # warning from a cast that would have made it infinite first.
    huge = np.zeros((2, 11, 16, 12))
    huge[0, 2, 5, 7] = -1e300
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ValueError, match=r"sv_hist: -1e\+?300 at index \(0, 2, 5, 7\) "
                                             r"\(beyond the float32 range"):
            p.predict(np.zeros((2, 16, 6)), huge, np.zeros((2, 11)), np.zeros((2, 11, 16)))
    with pytest.raises(trajrisk.Error):
        p.predict_scene(recording, 10 ** 9, 100)
