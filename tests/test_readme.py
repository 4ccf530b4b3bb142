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
    assert "W_hat(0) = [[0.]]" in out and "ROM attractive: True" in out
    assert "Floquet radius 0.0064, paper's 2.51" in out


def test_your_own_plant_runs_in_under_20_lines(capsys, tmp_path, monkeypatch):
    text = README.read_text()
    code = re.findall(r"```python\n(.*?)```", text[text.index("## Your own plant"):], re.S)[0]
    assert len(code.strip().splitlines()) < 20
    monkeypatch.chdir(tmp_path)  # it saves duffing_rom/ in the working folder
    exec(compile(code, str(README), "exec"), {})
    fit = float(re.search(r"Fit \(17\): ([-\d.]+)", capsys.readouterr().out).group(1))
    assert 0.99 < fit <= 1.0
    assert (tmp_path / "duffing_rom" / "model.json").is_file()
