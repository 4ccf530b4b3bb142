"""Saving and loading without pickle: round trips, references, tampering and versions."""

import json
import sys
import warnings

import numpy as np
import pytest

import momentmatch as mm
from momentmatch import persist

ESTIMATORS = {
    "m1": lambda: mm.PolynomialMoment(),
    "m2": lambda: mm.KernelMoment(n_repeats=1),
    # One (L, n1) pair or two: each pair compiles its own trainer, and a round trip needs no more.
    "m3": lambda: mm.NeuralMoment("gelu", search=mm.GLISrSearch(space=mm.SearchSpace(layers=(2, 3), widths=(8,)),
                                                                budget=3, n_initial=2), max_iter=20),
    "m4": lambda: mm.NeuralMoment("tanh", search=mm.GLISrSearch(space=mm.SearchSpace(layers=(2,), widths=(8,)),
                                                                budget=3, n_initial=2), max_iter=20),
    "m3-ensemble": lambda: mm.NeuralMoment(search=mm.FastSearch(n_trainings=6, n_random=3, ensemble=3, candidates=5),
                                           max_iter=20),
    "m4-ensemble": lambda: mm.NeuralMoment("tanh", search=mm.FastSearch(n_trainings=6, n_random=3, ensemble=2, splits=2,
                                                                        candidates=2, screen_splits=0), max_iter=20),
}


def _fit(name, data):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mm.GridBoundaryWarning)
        return ESTIMATORS[name]().fit(data)


@pytest.fixture(scope="module")
def s2_data():
    """S2's own generator is made of module-level functions, so a file can refer to it."""
    b = mm.benchmarks.get("s2")
    return mm.collect_data(b.system, b.generator, (400.0, 420.0), 300, noise_variance=1e-4, rng=0, **b.solver)


def _same(a, b):
    """Equal trees of dicts, lists, tuples, arrays and numbers, bit for bit and type for type."""
    assert type(a) is type(b), (a, b)
    if isinstance(a, dict):
        assert a.keys() == b.keys()
        for key in a:
            _same(a[key], b[key])
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b)
        for x, y in zip(a, b):
            _same(x, y)
    elif isinstance(a, np.ndarray):
        assert a.dtype == b.dtype and np.array_equal(a, b, equal_nan=True)
        assert a.flags.f_contiguous == b.flags.f_contiguous  # BLAS rounds by layout
    else:
        assert a == b or (a != a and b != b)


@pytest.mark.parametrize("name", list(ESTIMATORS))
def test_an_estimator_round_trips_bit_identically(name, lti, lti_data, tmp_path):
    est = _fit(name, lti_data)
    est.save(tmp_path / "model")
    back = mm.load(tmp_path / "model", generator=lti.generator)
    omega = np.vstack((lti_data.omega, 1.5 * lti_data.omega[:50]))
    assert type(back) is type(est) and back.get_params() == est.get_params()
    assert np.array_equal(back.predict(lti_data.omega), est.predict(lti_data.omega))
    assert np.array_equal(back.coverage(omega), est.coverage(omega))
    learned = {k: v for k, v in vars(est).items() if k.endswith("_") and k != "generator_"}
    _same(learned, {k: getattr(back, k) for k in learned})
    for kept in ("trials_", "cv_results_"):
        assert hasattr(back, kept) == hasattr(est, kept)


@pytest.mark.parametrize("delta", ["constant", "function"])
def test_a_reduced_model_round_trips_bit_identically(delta, lti, lti_data, tmp_path):
    est = _fit("m1", lti_data)
    gain = (lambda xi: np.array([1.0, 0.0])) if delta == "function" else np.array([1.0, 0.0])
    rom = mm.ReducedModel(lti.generator, est, gain)
    rom.save(tmp_path / "rom")
    metadata = json.loads((tmp_path / "rom" / persist.METADATA_FILE).read_text())
    assert metadata["must_pass"] == (["delta", "generator"] if delta == "function" else ["generator"])
    with pytest.raises(mm.ValidationError, match=r"generator: .*pass it again: load\(path, generator=\.\.\.\)"):
        mm.load(tmp_path / "rom", delta=gain)
    if delta == "function":
        with pytest.raises(mm.ValidationError, match=r"^delta: .*load\(path, delta=\.\.\.\)"):
            mm.load(tmp_path / "rom", generator=lti.generator)
    back = mm.load(tmp_path / "rom", generator=lti.generator, delta=gain if delta == "function" else None)
    t = np.linspace(0.0, 5.0, 50)
    u = np.sin(t)
    with pytest.warns(mm.ExtrapolationWarning, match="PolynomialMoment.predict: 100% of the 50 states"):
        assert np.array_equal(back.simulate(t, u, [0.1, 0.2]).y, rom.simulate(t, u, [0.1, 0.2]).y)
    assert np.array_equal(back.steady_state_output(lti_data.omega), rom.steady_state_output(lti_data.omega))


def test_module_level_functions_are_references_imported_only_when_allowed(s2_data, tmp_path):
    b = mm.benchmarks.get("s2")
    rom = mm.ReducedModel(b.generator, _fit("m1", s2_data), b.delta)
    rom.save(tmp_path / "rom")
    assert json.loads((tmp_path / "rom" / persist.METADATA_FILE).read_text())["must_pass"] == []
    with pytest.raises(mm.ValidationError, match="momentmatch.benchmarks.paper:_s2.*allow_imports=True"):
        mm.load(tmp_path / "rom")
    back = mm.load(tmp_path / "rom", allow_imports=True)
    assert back.generator.s is b.generator.s and back.delta is b.delta
    assert np.array_equal(back.steady_state_output(s2_data.omega), rom.steady_state_output(s2_data.omega))
    # A model saved before benchmarks became a package names the functions where they were.
    from momentmatch.references import resolve_reference

    assert resolve_reference("momentmatch.benchmarks:_s2", "generator") is b.generator.s
    assert resolve_reference("momentmatch.benchmarks:_delta2", "delta") is b.delta


def test_a_strictly_proper_estimator_needs_no_generator(s2_data, tmp_path):
    _fit("m1", s2_data).save(tmp_path / "m1")
    back = mm.load(tmp_path / "m1")
    assert back.generator_ is None and back.predict(s2_data.omega).shape == (300, 1)


def test_a_not_strictly_proper_estimator_asks_for_its_generator(tmp_path):
    from closed_forms import make_lti

    case = make_lti(strictly_proper=False)
    data = mm.collect_data(case.system, case.generator, (30.0, 40.0), 200)
    est = _fit("m1", data)
    est.save(tmp_path / "m1")
    with pytest.raises(mm.ValidationError, match="^generator: "):
        mm.load(tmp_path / "m1")
    assert np.array_equal(mm.load(tmp_path / "m1", generator=case.generator).predict(data.omega),
                          est.predict(data.omega))


def test_a_file_runs_no_code_unless_allowed(tmp_path, monkeypatch):
    """The generator's module has a side effect on import; load must not trigger it."""
    (tmp_path / "plant_with_side_effect.py").write_text(
        "import pathlib, numpy as np\nimport momentmatch as mm\n"
        "pathlib.Path(__file__).with_name('imported').touch()\n"
        "def s(w):\n    return np.array([w[1], -w[0]])\n"
        "def l(w):\n    return w[:1]\n"
        "generator = mm.SignalGenerator(s, l, np.array([1.0, 0.0]))\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    import plant_with_side_effect as plant

    est = mm.PolynomialMoment()
    rom_data = mm.Dataset(np.linspace(0, 6, 100), np.column_stack((np.cos(np.linspace(0, 6, 100)),
                                                                    -np.sin(np.linspace(0, 6, 100)))),
                          np.cos(np.linspace(0, 6, 100))[:, None], generator=plant.generator)
    rom = mm.ReducedModel(plant.generator, est.fit(rom_data), [1.0, 0.0])
    rom.save(tmp_path / "rom", references={"generator": "plant_with_side_effect:generator"})
    (tmp_path / "imported").unlink()
    monkeypatch.delitem(sys.modules, "plant_with_side_effect")
    with pytest.raises(mm.ValidationError, match="plant_with_side_effect:generator"):
        mm.load(tmp_path / "rom")
    assert not (tmp_path / "imported").exists()
    back = mm.load(tmp_path / "rom", allow_imports=True)
    assert (tmp_path / "imported").exists() and back.generator.d_omega == 2


@pytest.fixture
def saved(lti_data, tmp_path):
    _fit("m2", lti_data).save(tmp_path / "m2")
    return tmp_path / "m2"


def _edit(path, change):
    metadata = json.loads(path.read_text())
    change(metadata)
    path.write_text(json.dumps(metadata))


@pytest.mark.parametrize("damage, message", [
    (lambda d: (d / "arrays.npz").write_bytes((d / "arrays.npz").read_bytes()[:-100]), "arrays.npz: missing, or its checksum"),
    (lambda d: (d / "arrays.npz").unlink(), "arrays.npz: missing"),
    (lambda d: (d / "model.json").write_text((d / "model.json").read_text()[:-40]), "not valid JSON"),
    (lambda d: _edit(d / "model.json", lambda m: m["state"]["learned"].update(sigma_=2.0)), "checksum does not match"),
    (lambda d: _edit(d / "model.json", lambda m: m.update(format_version="3.0")), "format version '3.0'"),
    (lambda d: _edit(d / "model.json", lambda m: m.update(format="something else")), "not a momentmatch model"),
    (lambda d: (d / "model.json").unlink(), "holds no model.json"),
], ids=["truncated-arrays", "missing-arrays", "truncated-json", "edited-value", "major-version", "format", "no-json"])
def test_a_damaged_or_foreign_file_is_a_clear_error(saved, damage, message):
    damage(saved)
    with pytest.raises(mm.ValidationError, match=message):
        mm.load(saved)


def test_a_minor_version_is_read(saved):
    def bump(m):
        m["format_version"] = "2.7"
        m["metadata_sha256"] = persist._digest(m)

    _edit(saved / "model.json", bump)
    assert isinstance(mm.load(saved), mm.KernelMoment)


def test_save_errors(lti_data, tmp_path):
    (tmp_path / "file").write_text("x")
    est = _fit("m1", lti_data)
    with pytest.raises(mm.ValidationError, match="^path: .* is a file"):
        est.save(tmp_path / "file")
    with pytest.raises(mm.ValidationError, match="^references: unknown role 'moment'"):
        est.save(tmp_path / "x", references={"moment": "a:b"})
    with pytest.raises(mm.ValidationError, match="^references.generator: expected a reference 'module:attribute'"):
        est.save(tmp_path / "x", references={"generator": "no colon"})
    with pytest.raises(mm.ValidationError, match="^moment: only a reduced model of a fitted estimator"):
        mm.ReducedModel(mm.benchmarks.get("s2").generator, lambda w: w[:, :1], [1.0, 0.0]).save(tmp_path / "y")
    with pytest.raises(mm.ValidationError, match="^path: .* does not exist"):
        mm.load(tmp_path / "nowhere")
