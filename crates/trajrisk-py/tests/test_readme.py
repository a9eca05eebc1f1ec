"""The Python examples of the README and of docs/python.md run as written (from the repository
root)."""

import os
import re
import subprocess
import sys

import pytest


@pytest.mark.parametrize("page, heading", [("README.md", "## From Python"),
                                           ("docs/python.md", "## Example")])
def test_example_runs_as_written(repo, page, heading):
    text = (repo / page).read_text()
    section = text[text.index(heading):]
    blocks = re.findall(r"```python\n(.*?)```", section, re.S)
    assert blocks, f"no ```python block in the '{heading}' section of {page}"
    example = blocks[0]
    assert len(example.strip().splitlines()) <= 10
    run = subprocess.run([sys.executable, "-c", example], cwd=repo, capture_output=True,
                         text=True, timeout=300, env=dict(os.environ))
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip()
