"""The README's Python example runs as written (from the repository root)."""

import os
import re
import subprocess
import sys


def test_readme_example_runs_as_written(repo):
    text = (repo / "README.md").read_text()
    section = text[text.index("## From Python"):]
    blocks = re.findall(r"```python\n(.*?)```", section, re.S)
    assert blocks, "no ```python block in the README's 'From Python' section"
    example = blocks[0]
    assert len(example.strip().splitlines()) <= 10
    run = subprocess.run([sys.executable, "-c", example], cwd=repo, capture_output=True,
                         text=True, timeout=300, env=dict(os.environ))
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip()
