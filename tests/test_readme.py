"""The README's quickstart runs as written."""

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_quickstart_runs(capsys):
    code = re.findall(r"```python\n(.*?)```", README.read_text(), re.S)[0]
    exec(compile(code, str(README), "exec"), {})
    out = capsys.readouterr().out
    fit = float(re.search(r"Fit \(17\): ([-\d.]+)", out).group(1))
    assert 0.93 < fit <= 1.0
    assert "W_hat(0) = [[0.]]" in out and "ROM attractive: False" in out
