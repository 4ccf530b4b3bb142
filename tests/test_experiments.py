"""Several experiments: Dataset(experiment=...), Dataset.concatenate, CSV files, and coverage across them."""

import warnings

import numpy as np
import pytest

import momentmatch as mm

A = np.array([[-1.0, 0.5], [0.0, -2.0]])
B = np.array([[1.0], [0.5]])
S = np.array([[0.0, 0.8], [-0.8, 0.0]])
#: A plant whose moment is not linear, so that the amplitude of the generator matters.
PLANT = mm.NonlinearSystem(lambda x, u: A @ x + B @ u, lambda x, u: x[:1] + 0.5 * x[1:] ** 2 + 0.3 * x[:1] ** 3, 2,
                           jac=lambda x, u: A)


def _s(w):
    return S @ w


def _l(w):
    return w[:1]


def generator(amplitude):
    return mm.SignalGenerator(_s, _l, np.array([amplitude, 0.0]))


def data(amplitude, seed):
    return mm.collect_data(PLANT, generator(amplitude), window=(30.0, 45.0), n_samples=300, noise_variance=1e-4,
                           rng=seed)


def test_concatenate_numbers_the_experiments_and_checks_each_against_one_generator():
    first, second = data(0.5, 1), data(1.0, 2)
    both = mm.Dataset.concatenate([first, second])
    assert both.n_experiments == 2 and both.n_samples == 600 and both.generator is first.generator
    np.testing.assert_array_equal(both.experiment, np.repeat([0, 1], 300))
    np.testing.assert_array_equal(both.t, np.r_[first.t, second.t])  # times restart: another experiment
    three = mm.Dataset.concatenate([both, data(0.7, 3)], generator=generator(1.0))
    np.testing.assert_array_equal(np.unique(three.experiment), [0, 1, 2])
    assert "n_experiments=3" in repr(three)
    faster = mm.SignalGenerator(lambda w: 1.5 * S @ w, _l, np.array([1.0, 0.0]))
    with pytest.raises(mm.ValidationError, match="^omega: does not follow the generator"):
        mm.Dataset.concatenate([first, second], generator=faster)


@pytest.mark.parametrize("other, named", [
    (lambda d: mm.Dataset(d.t, d.omega[:, :1], d.z), "datasets: datasets\\[1\\] has d_omega = 1, but datasets\\[0\\] has 2"),
    (lambda d: mm.Dataset(d.t, d.omega, np.c_[d.z, d.z]), "datasets\\[1\\] has n_outputs = 2"),
    (lambda d: mm.Dataset(d.t, d.omega, d.z, generator=d.generator, strictly_proper=False),
     "datasets\\[1\\] has strictly_proper = False"),
])
def test_concatenate_refuses_datasets_that_differ(other, named):
    first = data(1.0, 1)
    with pytest.raises(mm.ValidationError, match=named):
        mm.Dataset.concatenate([first, other(first)])
    with pytest.raises(mm.ValidationError, match="datasets: expected a non-empty list"):
        mm.Dataset.concatenate([])


def test_bad_experiment_labels_are_refused():
    d = data(1.0, 1)
    with pytest.raises(mm.ValidationError, match="experiment: expected integers, one per sample, got an array of "
                                                 "float64"):
        mm.Dataset(d.t, d.omega, d.z, experiment=np.zeros(300))
    with pytest.raises(mm.ValidationError, match=r"experiment: experiment 0 is split in two \(its samples start "
                                                 r"again at row 200"):
        mm.Dataset(d.t, d.omega, d.z, experiment=np.r_[np.zeros(100, int), np.ones(100, int), np.zeros(100, int)])
    with pytest.raises(mm.ValidationError, match=r"experiment: expected shape \(300,\)"):
        mm.Dataset(d.t, d.omega, d.z, experiment=[0, 1])


def test_a_time_that_restarts_says_how_to_give_two_experiments():
    first, second = data(0.5, 1), data(1.0, 2)
    with pytest.raises(mm.ValidationError, match=r"t: expected strictly increasing times within an experiment, but "
                                                 r"t\[300\]=30.0 .* Dataset\(..., experiment=...\), an 'experiment' "
                                                 r"column .* Dataset.concatenate"):
        mm.Dataset(np.r_[first.t, second.t], np.r_[first.omega, second.omega], np.r_[first.z, second.z])


def test_csv_files_carry_the_experiment_column(tmp_path):
    both = mm.Dataset.concatenate([data(0.5, 1), data(1.0, 2)])
    both.to_csv(tmp_path / "both.csv")
    assert (tmp_path / "both.csv").read_text().splitlines()[0] == "experiment,t,omega_1,omega_2,z_1"
    back = mm.Dataset.from_csv(tmp_path / "both.csv", generator=generator(1.0))
    for name in ("t", "omega", "z", "experiment"):
        np.testing.assert_array_equal(getattr(back, name), getattr(both, name))
    data(1.0, 2).to_csv(tmp_path / "one.csv")  # one experiment: no column
    assert (tmp_path / "one.csv").read_text().startswith("t,omega_1")
    appended = tmp_path / "appended.csv"
    lines = (tmp_path / "one.csv").read_text().splitlines()
    appended.write_text("\n".join(lines + lines[1:]) + "\n")
    with pytest.raises(mm.ValidationError, match=r"appended.csv, line 302: expected strictly increasing times within "
                                                 r"an experiment, .* add an 'experiment' column"):
        mm.Dataset.from_csv(appended)
    text = (tmp_path / "both.csv").read_text().splitlines()
    (tmp_path / "split.csv").write_text("\n".join(text + [text[1]]) + "\n")
    with pytest.raises(mm.ValidationError, match=r"split.csv, line 602: experiment 0 starts again \(it ran from line "
                                                 r"2\)"):
        mm.Dataset.from_csv(tmp_path / "split.csv")
    (tmp_path / "bad.csv").write_text("experiment,t,omega_1,omega_2,z_1\n0,0,1,0,0\nx,1,1,0,0\n")
    with pytest.raises(mm.ValidationError, match=r"bad.csv, line 3, column experiment: expected an integer, got 'x'"):
        mm.Dataset.from_csv(tmp_path / "bad.csv")


def _fits(est, amplitudes=(0.5, 0.75, 1.0)):
    out = {}
    for a in amplitudes:
        test = mm.simulate(PLANT, generator(a), np.linspace(60.0, 70.0, 500))
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            y = est.predict(test.omega)
        warned = any(issubclass(w.category, mm.ExtrapolationWarning) for w in caught)
        out[a] = (mm.fit_index(test.y, y), warned)
    return out


@pytest.mark.parametrize("make", [mm.PolynomialMoment, lambda: mm.KernelMoment(n_repeats=1)], ids=["m1", "m2"])
def test_two_amplitudes_cover_both_orbits_and_one_does_not(make):
    """docs/design.md, "Several experiments": the 0.75 orbit between them counts as extrapolated."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mm.GridBoundaryWarning)
        both = make().fit(mm.Dataset.concatenate([data(0.5, 1), data(1.0, 2)]))
        alone = make().fit(data(1.0, 2))
    fits_both, fits_alone = _fits(both), _fits(alone)
    assert fits_both[0.5][0] > 0.99 and fits_both[1.0][0] > 0.99
    assert not fits_both[0.5][1] and not fits_both[1.0][1]
    assert fits_alone[0.5][1] and fits_alone[0.5][0] < fits_both[0.5][0] - 0.05  # extrapolated, and worse
    assert fits_both[0.75][1]  # more than 3 spacings from both data orbits


def test_a_seam_between_experiments_does_not_cover_the_space_between_them():
    t = np.linspace(0.0, 1.0, 50)
    inner = np.column_stack((0.5 + 0.01 * t, np.zeros(50)))
    outer = np.column_stack((1.5 + 0.01 * t, np.zeros(50)))
    omega, z = np.r_[inner, outer], np.ones(100)
    midway = np.array([[1.0, 0.0]])
    one = mm.PolynomialMoment(degree=1).fit(mm.Dataset(np.r_[t, t + 2.0], omega, z))  # one experiment: a jump
    two = mm.PolynomialMoment(degree=1).fit(mm.Dataset(np.r_[t, t], omega, z, experiment=np.repeat([0, 1], 50)))
    assert one.coverage(midway)[0] > 100.0  # the spacing comes from the data's geometry: no jump counts
    assert two.coverage(midway)[0] == one.coverage(midway)[0]


def test_momentmatch_fit_takes_several_files_or_one_with_the_column(tmp_path, monkeypatch):
    from momentmatch.cli import main

    monkeypatch.syspath_prepend(str(tmp_path))
    (tmp_path / "amplitudes.py").write_text("import numpy as np\nimport momentmatch as mm\nfrom test_experiments "
                                            "import generator\nunit = generator(1.0)\n")
    monkeypatch.syspath_prepend(str(__import__("pathlib").Path(__file__).parent))
    first, second = data(0.5, 1), data(1.0, 2)
    first.to_csv(tmp_path / "a.csv")
    second.to_csv(tmp_path / "b.csv")
    mm.Dataset.concatenate([first, second]).to_csv(tmp_path / "both.csv")
    assert main(["fit", str(tmp_path / "a.csv"), str(tmp_path / "b.csv"), "--generator", "amplitudes:unit",
                 "--method", "m1", "--out", str(tmp_path / "two")]) == 0
    assert main(["fit", str(tmp_path / "both.csv"), "--generator", "amplitudes:unit", "--method", "m1",
                 "--out", str(tmp_path / "one")]) == 0
    library = mm.PolynomialMoment().fit(mm.Dataset.concatenate([first, second]))
    for folder in ("two", "one"):
        loaded = mm.load(tmp_path / folder, allow_imports=True)
        np.testing.assert_array_equal(loaded.coef_, library.coef_)
        np.testing.assert_array_equal(loaded.data_spacings_, library.data_spacings_)
