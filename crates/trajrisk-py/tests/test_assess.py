"""trajrisk.assess against the `trajrisk risk` command on the scene fixtures (same numbers to
1e-9), the result's shapes, the uncertainty-aware mode's limits, and the errors."""

import json
import math
import subprocess

import numpy as np
import pytest

import trajrisk
from conftest import cli_error

SCENES = sorted(
    p.name for p in (__import__("conftest").REPO / "testdata" / "scenes").glob("*.json")
)


def run_cli(cli, scene_path, tmp_path):
    out = tmp_path / "out"
    run = subprocess.run([str(cli), "risk", "--scene", str(scene_path), "--json", "--out",
                          str(out)], capture_output=True, text=True, check=True)
    summary = json.loads(run.stdout)
    full = json.loads((out / "risk.json").read_text())
    return summary, full


def close(a, b, where):
    if isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(a, bool):
        assert abs(a - b) <= 1e-9, f"{where}: {a} vs {b}"
    else:
        assert a == b, f"{where}: {a!r} vs {b!r}"


def compare(cli_obj, py_obj, where, missing):
    """Every field the command prints that the module has too must agree; fields the module
    lacks are collected."""
    for key, value in cli_obj.items():
        if key not in py_obj:
            missing.add(key)
            continue
        if isinstance(value, list) and value and isinstance(value[0], dict):
            assert len(value) == len(py_obj[key]), f"{where}.{key}: length"
            for k, (a, b) in enumerate(zip(value, py_obj[key])):
                compare(a, b, f"{where}.{key}[{k}]", missing)
        elif isinstance(value, dict):
            compare(value, py_obj[key], f"{where}.{key}", missing)
        else:
            close(value, py_obj[key], f"{where}.{key}")


@pytest.mark.parametrize("name", SCENES)
def test_assess_equals_the_command(name, repo, cli, tmp_path):
    path = repo / "testdata" / "scenes" / name
    summary, full = run_cli(cli, path, tmp_path)
    for scene in (path, json.loads(path.read_text()), path.read_text()):
        r = trajrisk.assess(scene)
        missing = set()
        compare({"candidates": summary["candidates"]}, {"candidates": r.candidates}, name,
                missing)
        compare(summary["recommended"], r.recommended, f"{name}.recommended", missing)
        for key in ("optional", "criterion_reference", "in_union", "out_of_reach"):
            if key in summary:
                compare({key: summary[key]}, {key: getattr(r, key)}, name, missing)
        # The fields every version of the command has are all there.
        assert not missing & {"lateral", "target_y_m", "accel_mps2", "max_risk", "vehicles",
                              "id", "ttc_s", "min_distance_m"}, missing
        np.testing.assert_allclose(r.time_s, full["time_s"], rtol=0, atol=1e-12)
        np.testing.assert_allclose(r.accel_mps2, full["accel_mps2"], rtol=0, atol=1e-9)
        assert r.laterals == [m["lateral"] for m in full["maps"]]
        assert r.target_y_m == [m["target_y_m"] for m in full["maps"]]
        cli_maps = np.array([m["risk"] for m in full["maps"]])
        assert r.maps.shape == cli_maps.shape == (len(full["maps"]), len(full["accel_mps2"]),
                                                  len(full["time_s"]))
        np.testing.assert_allclose(r.maps, cli_maps, rtol=0, atol=1e-9)


def test_candidates_are_map_major_and_summarise_their_maps(repo):
    r = trajrisk.assess(repo / "testdata" / "scenes" / "cut_in.json")
    maps, cands = r.maps, r.candidates
    assert len(cands) == maps.shape[0] * maps.shape[1]
    assert r.max_risk.shape == maps.shape[:2]
    for i, c in enumerate(cands):
        lat, a = divmod(i, maps.shape[1])
        assert c["lateral"] == r.laterals[lat]
        assert c["accel_mps2"] == pytest.approx(r.accel_mps2[a], abs=1e-12)
        assert c["max_risk"] == pytest.approx(maps[lat, a].max(), abs=1e-12)
        assert r.max_risk[lat, a] == c["max_risk"]
        assert 0.0 <= c["max_risk"] <= 1.0
    rec = r.recommended
    assert isinstance(rec["reason"], str) and rec["reason"]
    assert cands[rec["index"]]["accel_mps2"] == rec["accel_mps2"]
    for o in r.optional:
        assert o["accel_min_mps2"] <= o["accel_max_mps2"]
    assert "recommended" in repr(r)


def cut_in(repo):
    return json.loads((repo / "testdata" / "scenes" / "cut_in.json").read_text())


def predicted_ids(scene):
    return [v["id"] for v in scene["others"] if v.get("predicted")]


def test_uncertainty_with_vanishing_spread_is_the_mean_mode(repo):
    scene = cut_in(repo)
    ids = predicted_ids(scene)
    assert ids, "the fixture has predicted vehicles"
    n = {v["id"]: len(v["predicted"]) for v in scene["others"] if v.get("predicted")}
    tiny = {i: np.tile([1e-7, 1e-7, 0.0], (n[i], 1)) for i in ids}
    r = trajrisk.assess(scene, covariances=tiny, samples=4, seed=1)
    assert r.samples == 4
    assert r.expected_maps.shape == r.maps.shape
    # The risk kernel computes in f32; the expected mode multiplies per-vehicle factors in
    # another order, so the two agree to a few f32 roundings, not exactly.
    np.testing.assert_allclose(r.expected_maps, r.maps, atol=1e-4)
    for c in r.candidates:
        touches = any(v["collides"] for v in c["vehicles"])
        assert c["collision_probability"] == (1.0 if touches else 0.0)
        assert c["expected_max_risk"] == pytest.approx(c["max_risk"], abs=1e-4)


def widening_covariances(scene):
    """Per predicted vehicle, sigmas growing from (0.2, 0.1) m to (3, 1) m, no correlation."""
    n = {v["id"]: len(v["predicted"]) for v in scene["others"] if v.get("predicted")}
    return {i: np.column_stack([np.linspace(0.2, 3.0, k), np.linspace(0.1, 1.0, k), np.zeros(k)])
            for i, k in n.items()}


def test_uncertainty_is_seeded_and_bounded(repo):
    scene = cut_in(repo)
    wide = widening_covariances(scene)
    a = trajrisk.assess(scene, covariances=wide, samples=20, seed=3)
    b = trajrisk.assess(scene, covariances=wide, samples=20, seed=3)
    c = trajrisk.assess(scene, covariances=wide, samples=20, seed=4)
    np.testing.assert_array_equal(a.expected_maps, b.expected_maps)
    assert not np.array_equal(a.expected_maps, c.expected_maps)
    assert np.all((a.expected_maps >= 0) & (a.expected_maps <= 1))
    for cand in a.candidates:
        assert 0.0 <= cand["collision_probability"] <= 1.0
    # No covariances: the mean mode only.
    assert trajrisk.assess(scene).expected_maps is None


@pytest.mark.parametrize(
    "mutate, error, message",
    [
        (lambda s: s["ego"].pop("x_m"), ValueError, "scene: ego: missing field `x_m`"),
        (lambda s: s.update(speed=3), ValueError, "scene: speed: unknown field `speed`"),
        (lambda s: s["others"][0].update(x_m=float("nan")), ValueError,
         "scene: invalid scene: others[0].x_m must be a finite number, got NaN"),
        (lambda s: s.update(horizon_s=-1.0), ValueError, "scene: invalid scene"),
    ],
)
def test_bad_scenes_name_the_field(repo, mutate, error, message):
    scene = cut_in(repo)
    mutate(scene)
    with pytest.raises(error) as info:
        trajrisk.assess(scene)
    assert message in str(info.value)


def test_json_errors_have_line_and_column_as_the_command(repo, cli, tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text('{\n  "horizon_s": 5.0,\n  "step_s": oops\n}\n')
    with pytest.raises(ValueError) as info:
        trajrisk.assess(bad)
    run = subprocess.run([str(cli), "risk", "--scene", str(bad)], capture_output=True, text=True)
    assert run.returncode != 0
    # The command prints "error: <message>", the module raises the same message.
    assert f"error: {info.value}" in run.stderr
    assert "line 3 column" in str(info.value)


def test_missing_scene_file_is_file_not_found(tmp_path):
    with pytest.raises(FileNotFoundError, match="reading scene"):
        trajrisk.assess(tmp_path / "nope.json")


def test_config_dict_and_errors(repo, cli, tmp_path):
    scene = cut_in(repo)
    default = trajrisk.assess(scene)
    literal = trajrisk.assess(scene, {"no_contact_ttc": "horizon"})
    assert not np.array_equal(default.maps, literal.maps)
    with pytest.raises(ValueError, match="config: no_such_key: unknown field `no_such_key`"):
        trajrisk.assess(scene, {"no_such_key": 1})
    toml = tmp_path / "run.toml"
    toml.write_text('[risk]\nno_contact_ttc = "horizon"\n')
    np.testing.assert_array_equal(trajrisk.assess(scene, toml).maps, literal.maps)
    toml.write_text("[risk]\nno_such_key = 1\n")
    with pytest.raises(trajrisk.Error) as info:
        trajrisk.assess(scene, toml)
    scene_file = repo / "testdata" / "scenes" / "cut_in.json"
    assert str(info.value) == cli_error(cli, "risk", "--scene", scene_file, "--config", toml)
    with pytest.raises(FileNotFoundError):
        trajrisk.assess(scene, tmp_path / "missing.toml")
    with pytest.raises(TypeError, match="config: expected None"):
        trajrisk.assess(scene, 3)


def test_student_t_covariances(repo):
    scene = cut_in(repo)
    ids = predicted_ids(scene)
    wide = widening_covariances(scene)
    # A t with very many degrees of freedom is the Gaussian: the same draws to rounding.
    big = {i: np.column_stack([w, np.full(len(w), 1e9)]) for i, w in wide.items()}
    a = trajrisk.assess(scene, covariances=wide, samples=20, seed=3)
    b = trajrisk.assess(scene, covariances=big, samples=20, seed=3)
    np.testing.assert_allclose(a.expected_maps, b.expected_maps, rtol=0, atol=1e-6)
    # Heavy tails on the same scales: other draws, risks still in [0, 1].
    heavy = {i: np.column_stack([w, np.full(len(w), 1.5)]) for i, w in wide.items()}
    t = trajrisk.assess(scene, covariances=heavy, samples=20, seed=3)
    assert not np.array_equal(t.expected_maps, a.expected_maps)
    assert np.all((t.expected_maps >= 0) & (t.expected_maps <= 1))
    i = ids[0]
    bad = big[i].copy()
    bad[2, 3] = 0.5
    with pytest.raises(ValueError, match=rf"covariances\[{i}\]: row 2: dof = 0.5 \(must be >= 1"):
        trajrisk.assess(scene, covariances={i: bad})
    bad[2, 3] = np.inf
    with pytest.raises(ValueError, match=rf"covariances\[{i}\]: inf at index \(2, 3\)"):
        trajrisk.assess(scene, covariances={i: bad})


def test_bad_covariances_name_the_vehicle(repo):
    scene = cut_in(repo)
    i = predicted_ids(scene)[0]
    n = next(len(v["predicted"]) for v in scene["others"] if v["id"] == i)
    with pytest.raises(ValueError, match=rf"covariances\[{i}\]: expected shape \({n}, 3\)"):
        trajrisk.assess(scene, covariances={i: np.ones((n, 2))})
    bad = np.tile([1.0, 1.0, 0.0], (n, 1))
    bad[4, 2] = 1.5
    with pytest.raises(ValueError, match=rf"covariances\[{i}\]: row 4: .*rho in \(-1, 1\)"):
        trajrisk.assess(scene, covariances={i: bad})
    with pytest.raises(ValueError, match="covariances\\[999\\]: the scene has no other vehicle"):
        trajrisk.assess(scene, covariances={999: np.ones((n, 3))})
    with pytest.raises(TypeError, match="scene: expected a dict"):
        trajrisk.assess(42)


def test_numpy_arrays_in_a_scene_dict_read_as_lists(repo):
    scene = cut_in(repo)
    with_arrays = json.loads(json.dumps(scene))
    for v in with_arrays["others"]:
        if v.get("predicted"):
            v["predicted"] = np.array(v["predicted"])
    with_arrays["lanes_y_m"] = np.array(with_arrays.get("lanes_y_m") or [2.0, 6.0])
    if "lanes_y_m" not in scene:
        scene["lanes_y_m"] = [2.0, 6.0]
    np.testing.assert_array_equal(trajrisk.assess(with_arrays).maps, trajrisk.assess(scene).maps)
