"""trajrisk.replay against the command it mirrors, and the decision over modes from Python."""

import json
import subprocess

import pytest

import trajrisk


def test_replay_matches_the_command(repo, cli):
    fixture = repo / "testdata" / "real-us101" / "USA_US101-4_1_T-1.xml.gz"
    result = trajrisk.replay(fixture, "commonroad", samples=4, progress=False)
    run = subprocess.run(
        [str(cli), "replay", "--format", "commonroad", "--input", str(fixture),
         "--samples", "4", "--json"],
        capture_output=True, text=True, check=True)
    assert result == json.loads(run.stdout)
    summary = result["summary"]
    assert summary["scenes"] == len(result["scenes"]) > 0
    assert sum(b["candidates"] for b in summary["reliability"]) >= 101 * summary["scenes"]


def test_replay_lists_the_candidates_as_the_command_does(repo, cli):
    fixture = repo / "testdata" / "real-us101" / "USA_US101-4_1_T-1.xml.gz"
    result = trajrisk.replay(fixture, "commonroad", samples=4, candidates=True, progress=False)
    run = subprocess.run(
        [str(cli), "replay", "--format", "commonroad", "--input", str(fixture),
         "--samples", "4", "--candidates", "--json"],
        capture_output=True, text=True, check=True)
    assert result == json.loads(run.stdout)
    for scene in result["scenes"]:
        chosen = scene["predicted"]
        rows = [c for c in scene["candidates"]
                if (c["lateral"], c["accel_mps2"]) == (chosen["lateral"], chosen["accel_mps2"])]
        assert len(rows) == 1
        assert rows[0]["touches_ahead"] == (chosen["touches_ahead"] is not None)


def test_replay_without_a_complete_window_raises(repo):
    with pytest.raises(trajrisk.Error, match="no scene to replay"):
        trajrisk.replay(repo / "testdata" / "commonroad" / "straight_2018a.xml", "commonroad",
                        samples=1, progress=False)


def _scene(probability_cut_in):
    """The ego at 30 m/s in the middle lane; a car 15 m ahead in the left lane at 27 m/s cuts
    in over 3 s with the given probability, or keeps its lane."""
    import math

    steps = [0.2 * k for k in range(1, 26)]
    cut = [[15 + 27 * t, 10 - 4 * (1 - math.cos(math.pi * min(t / 3, 1))) / 2] for t in steps]
    keep = [[15 + 27 * t, 10.0] for t in steps]
    car = {"id": 1, "x_m": 15, "y_m": 10, "vx_mps": 27, "vy_mps": 0, "ax_mps2": 0,
           "ay_mps2": 0, "length_m": 5.21, "width_m": 2.04, "slot": "lf",
           "modes": [{"probability": probability_cut_in, "predicted": cut},
                     {"probability": 1 - probability_cut_in, "predicted": keep}]}
    return {"horizon_s": 5.0, "step_s": 0.2, "lanes_y_m": [2.0, 6.0, 10.0],
            "ego": {"x_m": 0, "y_m": 6, "vx_mps": 30, "vy_mps": 0, "ax_mps2": 0,
                    "ay_mps2": 0, "length_m": 5.21, "width_m": 2.04},
            "others": [car]}


def test_a_likely_cut_in_rules_out_keeping_speed():
    # At constant speed the ego touches the cutting-in car after about 3.3 s, and misses it
    # when it keeps its lane: P(contact) is the cut-in's probability.
    for p, admissible in [(0.3, False), (0.005, True)]:
        a = trajrisk.assess(_scene(p))
        keep0 = next(c for c in a.candidates
                     if c["lateral"] == "keep" and c["accel_mps2"] == 0.0)
        assert keep0["collision_probability"] == pytest.approx(p, abs=1e-9)
        assert keep0["admissible"] is admissible
        assert a.recommended["collision_probability"] <= 0.01


def test_bad_modes_name_the_vehicle_and_field():
    s = _scene(0.3)
    s["others"][0]["modes"][1]["probability"] = 0.6
    # A bad scene is a ValueError naming the field, as every scene error of the module.
    with pytest.raises(ValueError, match=r"others\[0\]\.modes: the probabilities sum"):
        trajrisk.assess(s)
    s = _scene(0.3)
    s["others"][0]["predicted"] = s["others"][0]["modes"][0]["predicted"]
    with pytest.raises(ValueError, match="either `predicted` or `modes`"):
        trajrisk.assess(s)
