"""A Dataset made with a generator checks that omega follows d omega/dt = s(omega) (docs/design.md)."""

import numpy as np
import pytest

import momentmatch as mm
from momentmatch.trajectory_check import TRAJECTORY_RTOL, step_mismatch

S = np.array([[0.0, 1.0], [-1.0, 0.0]])
HARMONIC = mm.SignalGenerator(lambda w: S @ w, lambda w: w[:1], np.array([1.0, 0.0]))


def _orbit(t, frequency=1.0, amplitude=1.0):
    return amplitude * np.column_stack((np.cos(frequency * t), -np.sin(frequency * t)))


def test_generator_states_pass_with_a_wide_margin():
    """The default tolerance sits four decades above what noise-free states miss by."""
    for name in ("s1", "s2"):
        b = mm.benchmarks.get(name)
        data, _, _ = b.sample_run(3)  # collect_data checks it: passing is the test
        mismatch, _, _ = step_mismatch(b.generator, data.t, data.omega, data.experiment)
        assert mismatch.max() < 2e-6 < TRAJECTORY_RTOL / 1e3
    t = np.linspace(0.0, 20.0, 500)
    exact, _, _ = step_mismatch(HARMONIC, t, _orbit(t), np.zeros(500, dtype=int))
    assert exact.max() < 1e-6
    rounded = np.round(_orbit(t), 4)  # a CSV written with 4 decimals still passes
    mm.Dataset(t, rounded, np.ones(500), generator=HARMONIC)


def test_a_flipped_sign_is_named():
    b = mm.benchmarks.get("s2")  # Lotka-Volterra: only the flipped component itself restores the flow
    data, _, _ = b.sample_run(0)
    flipped = data.omega * np.array([1.0, -1.0])
    with pytest.raises(mm.ValidationError, match=r"^omega: does not follow the generator .* omega_2 has the "
                                                 r"opposite sign") as info:
        mm.Dataset(data.t, flipped, data.z, generator=b.generator)
    assert info.value.loc == ('omega',)
    t = np.linspace(0.0, 20.0, 500)  # a harmonic generator runs backwards with either sign flipped
    with pytest.raises(mm.ValidationError, match=r"One of omega_1, omega_2 has the opposite sign"):
        mm.Dataset(t, _orbit(t) * np.array([1.0, -1.0]), np.ones(500), generator=HARMONIC)


def test_time_in_milliseconds_is_named():
    t = np.linspace(0.0, 20.0, 500)
    with pytest.raises(mm.ValidationError, match=r"t seems to be in another unit .* t x 0.001 follows s "
                                                 r"\(milliseconds for seconds\?\)"):
        mm.Dataset(1000.0 * t, _orbit(t), np.ones(500), generator=HARMONIC)


def test_another_generator_and_noisy_omega_are_told_apart_from_sign_and_units():
    t = np.linspace(0.0, 20.0, 500)
    with pytest.raises(mm.ValidationError, match="misses the flow of s by .* No flipped sign or time unit explains "
                                                 "it: .* another generator .* trajectory_rtol=None"):
        mm.Dataset(t, _orbit(t, frequency=1.3), np.ones(500), generator=HARMONIC)
    noisy = _orbit(t) + 1e-2 * np.random.default_rng(0).standard_normal((500, 2))
    with pytest.raises(mm.ValidationError, match="trajectory_rtol=None"):
        mm.Dataset(t, noisy, np.ones(500), generator=HARMONIC)
    data = mm.Dataset(t, noisy, np.ones(500), generator=HARMONIC, trajectory_rtol=None)  # the check is off
    assert data.n_samples == 500


def test_the_check_runs_within_each_experiment_only(tmp_path):
    t = np.linspace(0.0, 10.0, 200)
    two = mm.Dataset(np.r_[t, t], np.r_[_orbit(t), _orbit(t, amplitude=0.5)], np.ones(400), generator=HARMONIC,
                     experiment=np.repeat([0, 1], 200))
    assert two.n_experiments == 2
    path = tmp_path / "flipped.csv"
    mm.Dataset(t, _orbit(t) * np.array([1.0, -1.0]), np.ones(200)).to_csv(path)  # no generator: not checked
    with pytest.raises(mm.ValidationError, match=r"flipped.csv: omega: .* has the opposite sign") as info:
        mm.Dataset.from_csv(path, generator=HARMONIC)
    assert info.value.loc == ('omega',)
    assert mm.Dataset.from_csv(path, generator=HARMONIC, trajectory_rtol=None).n_samples == 200
    with pytest.raises(mm.ValidationError, match="trajectory_rtol: expected a positive finite number"):
        mm.Dataset(t, _orbit(t), np.ones(200), generator=HARMONIC, trajectory_rtol=-1.0)


def test_dense_rounded_data_pass():
    """Spans of several samples: rounding to 4 decimals at 1 kHz and 1 rad/s is no mismatch."""
    t = np.linspace(0.0, 20.0, 20001)
    mm.Dataset(t, np.round(_orbit(t), 4), np.ones(20001), generator=HARMONIC)
    mismatch, first, last = step_mismatch(HARMONIC, t, _orbit(t), np.zeros(20001, dtype=int))
    span = last - first
    assert np.all(span == span[0]) and 25 <= span[0] <= 26  # 25 steps of 1e-3 rad turn it by 2.5%
    assert mismatch.max() < 1e-6


def test_momentmatch_fit_gives_its_own_advice_and_takes_the_tolerance(tmp_path, monkeypatch, capsys):
    from momentmatch.cli import main

    monkeypatch.syspath_prepend(str(tmp_path))
    (tmp_path / "harmonic.py").write_text("import numpy as np\nimport momentmatch as mm\nS = np.array([[0.0, 1.0], "
                                          "[-1.0, 0.0]])\ngenerator = mm.SignalGenerator(lambda w: S @ w, "
                                          "lambda w: w[:1], np.array([1.0, 0.0]))\n")
    t = np.linspace(0.0, 20.0, 500)
    noisy = _orbit(t) + 1e-2 * np.random.default_rng(0).standard_normal((500, 2))
    mm.Dataset(t, noisy, _orbit(t)[:, :1] ** 2).to_csv(tmp_path / "noisy.csv")
    argv = ["fit", str(tmp_path / "noisy.csv"), "--generator", "harmonic:generator", "--method", "m1"]
    assert main([*argv, "--out", str(tmp_path / "refused")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("momentmatch: error: ") and err.count("\n") == 1
    assert "noisy.csv: omega: does not follow the generator" in err
    assert err.rstrip().endswith("--trajectory-rtol none skips this check") and "trajectory_rtol=None" not in err
    assert main([*argv, "--trajectory-rtol", "none", "--delta", "design", "--out", str(tmp_path / "m1")]) == 0
    rom = mm.load(tmp_path / "m1" / "reduced_model", allow_imports=True)
    assert isinstance(rom.delta, mm.ConstantDelta) and rom.is_attractive(30.0)
