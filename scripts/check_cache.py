#!/usr/bin/env python3
"""Loads a trajrisk sample cache with Python's `safetensors` package as it is (numpy backend)
and checks every tensor against the manifest. CI runs it on the demo's cache.

usage: check_cache.py CACHE_DIR
"""
import json
import sys

import numpy as np
from safetensors.numpy import load_file


def main():
    d = sys.argv[1]
    manifest = json.load(open(f"{d}/manifest.json"))
    t = load_file(f"{d}/samples.safetensors")
    n, h, f = manifest["samples"], manifest["history_len"], manifest["future_len"]
    s = len(manifest["slots"])
    expected = {
        "ov_hist": (np.float32, (n, h, 6)),
        "sv_hist": (np.float32, (n, s, h, 12)),
        "sv_mask": (np.float32, (n, s)),
        "sv_hist_valid": (np.float32, (n, s, h)),
        "sv_id": (np.int32, (n, s)),
        "fut": (np.float32, (n, f, 2)),
        "recording": (np.int32, (n,)),
        "vehicle_id": (np.int32, (n,)),
        "t0_frame": (np.int32, (n,)),
        "split": (np.uint8, (n,)),
    }
    for name, (dtype, shape) in expected.items():
        a = t[name]
        assert a.dtype == dtype and a.shape == shape, f"{name}: {a.dtype} {a.shape}, expected {dtype} {shape}"
    assert np.all(t["ov_hist"][:, -1, :2] == 0), "the OV must be at the origin at t0"
    assert np.all(np.isfinite(t["sv_hist"])) and np.all(np.isfinite(t["fut"]))
    counts = np.bincount(t["split"], minlength=3)
    print(f"python safetensors: {n} samples, splits train/val/test = {counts.tolist()}, all shapes match")


if __name__ == "__main__":
    main()
