#!/usr/bin/env python3
"""The fold of a by-file cross-validation on real-us101 for one test file: prints
configs/real-us101.toml with the fold's split appended (the test file; for early stopping the
first remaining file by name with windows, not sharing a vehicle with the test file; its
partners stay in training) and training windows every 0.2 s.

    scripts/real_us101_fold.py TEST_NAME INPUT... > fold.toml
"""

import os
import sys
import tomllib


def main(test, inputs):
    files = sorted(os.path.basename(f)[: -len(".xml.gz")] for f in inputs)
    with open("configs/real-us101.toml", "rb") as f:
        groups = tomllib.load(f)["data"]["split"]["groups"]
    linked = {b for g in groups if test in g for b in g}
    # USA_US101-14 has no complete 8 s window: it cannot validate.
    val = next(f for f in files if f not in (test, "USA_US101-14_1_T-1") and f not in linked)
    with open("configs/real-us101.toml") as f:
        sys.stdout.write(f.read())
    sys.stdout.write(
        f'test_files = ["{test}"]\nval_files = ["{val}"]\nisolate_val = false\n\n'
        "[data]\ntrain_stride_s = 0.2\n"
    )


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2:])
