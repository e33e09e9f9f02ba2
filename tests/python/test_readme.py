"""Every Python block of README.md runs as printed. A line that is meant to raise says so in
its comment (``# InfeasibleError: ...``): the block may stop there with that error, and only
there."""

import pathlib
import re
import traceback

import pytest

import flatfall

README = pathlib.Path(__file__).resolve().parents[2] / "README.md"
BLOCKS = re.findall(r"```python\n(.*?)```", README.read_text(), re.S)


def test_readme_has_python_blocks():
    assert len(BLOCKS) >= 3


@pytest.mark.parametrize("index", range(len(BLOCKS)))
def test_readme_python_block_runs(index):
    name = f"README.md python block {index + 1}"
    code = BLOCKS[index]
    try:
        exec(compile(code, name, "exec"), {"__name__": "readme"})
    except flatfall.FlatfallError as e:
        frames = [f for f in traceback.extract_tb(e.__traceback__) if f.filename == name]
        line = code.splitlines()[frames[-1].lineno - 1]
        assert f"# {type(e).__name__}" in line, f"{name} raised {e!r} at: {line}"
        # The raising line is the block's last statement.
        assert frames[-1].lineno == len(code.rstrip().splitlines())
