"""The README's Python example runs and prints what the README says it prints."""

import contextlib
import io
import re
from pathlib import Path

README = Path(__file__).resolve().parent.parent / "README.md"


def test_python_api_example_prints_what_the_readme_shows():
    text = README.read_text()
    block = re.search(r"## Python API\n\n```python\n(.*?)```", text, re.S).group(1)
    expected = [line[2:] for line in block.splitlines() if line.startswith("# ")][-1]
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(block, "README.md", "exec"), {})
    assert out.getvalue().strip() == expected.strip()
    upper = float(re.search(r"R\* <= ([0-9.]+)", expected).group(1))
    assert 0.4 <= upper <= 0.41  # certified above the example's exact R* = 0.4, and tight


def test_the_two_setup_commands_come_first():
    text = README.read_text()
    first_block = re.search(r"```bash\n(.*?)```", text, re.S).group(1)
    commands = [line.split("#")[0].strip() for line in first_block.splitlines() if line.strip()]
    assert commands == ["./run.sh demo", "./run.sh test"]
    ci = (README.parent / ".ci" / "run").read_text()
    assert "./run.sh test" in ci and "./run.sh demo" in ci
