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


def cli_error(cli, *args) -> str:
    """The message of a failing command as the module words it: the command prints
    `error: A` and `  caused by: B` lines, the module raises "A: B"."""
    import subprocess

    run = subprocess.run([str(cli), *map(str, args)], capture_output=True, text=True)
    assert run.returncode != 0, run.stdout
    parts = []
    for line in run.stderr.splitlines():
        if line.startswith("error: "):
            parts = [line[len("error: "):]]
        elif line.startswith("  caused by: "):
            parts.append(line[len("  caused by: "):])
        elif parts:
            parts[-1] += "\n" + line
    return ": ".join(parts)
