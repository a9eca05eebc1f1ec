"""Shared fixtures: the repository root (tests read its testdata/ and models/ only)."""

import pathlib

import pytest

REPO = pathlib.Path(__file__).resolve().parents[3]


@pytest.fixture(scope="session")
def repo() -> pathlib.Path:
    return REPO


@pytest.fixture(scope="session")
def cli(repo) -> pathlib.Path:
    """The `trajrisk` binary of this checkout (TRAJRISK_CLI, else target/release, built if
    missing), to compare the module with the command."""
    import os
    import subprocess

    if os.environ.get("TRAJRISK_CLI"):
        return pathlib.Path(os.environ["TRAJRISK_CLI"])
    binary = repo / "target" / "release" / "trajrisk"
    if not binary.exists():
        subprocess.run(["cargo", "build", "--release", "--locked", "-p", "trajrisk-cli"],
                       cwd=repo, check=True)
    return binary
