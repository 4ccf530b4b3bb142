"""Models saved by earlier versions load, through persist.MIGRATIONS, and predict what they predicted then.

The fixtures in tests/saved_models/ were written by tests/saved_models/make_fixtures.py
with the code of each earlier version: 0.1.0, 0.2.0, and the commit before each
learned attribute that older files lack (its docstring says how).
"""

import json
import warnings
from pathlib import Path

import numpy as np
import pytest

import momentmatch as mm
from momentmatch import persist
from saved_models import make_fixtures

FIXTURES = Path(__file__).parent / "saved_models"
#: Folder -> the commit whose code wrote it, and why that one.
VERSIONS = {
    "before-y_ndim": "679668b, before fit(X, y) recorded y_ndim_",
    "0.1.0": "0f5de45, the last commit of 0.1.0",
    "0.2.0": "36917d9, the release of 0.2.0",
    "before-members": "b9ae79e, before the neural ensemble (members_)",
    "before-ema_decay": "7f87235, before weight averaging (ema_decay_)",
    "before-rank": "2bd4c86, before M1 recorded rank_ in every fit",
    "before-candidates": "134092f, before the fast tuner's screening (candidates_)",
    "before-search": "91c9b2f, the last of format 1.1: NeuralMoment's 0.2 keywords, before search=",
    "before-architecture": "0cb153a, the last of format 2.0: before NeuralMoment's architecture (architecture_)",
}
#: The format each fixture was saved in (1.0 unless named).
FORMATS = {"before-search": "1.1", "before-architecture": "2.0"}
MODELS = ("m1", "m2", "m3", "rom")
S = np.array([[0.0, 0.7], [-0.7, 0.0]])
GENERATOR = mm.SignalGenerator(lambda w: S @ w, lambda w: w[:1], np.array([1.0, 0.0]))


def test_every_fixture_folder_is_listed():
    # __pycache__: make_fixtures.py's, where Python writes bytecode (make test lets it).
    folders = [p.name for p in FIXTURES.iterdir() if p.is_dir() and p.name != "__pycache__"]
    assert sorted(folders) == sorted(VERSIONS)


@pytest.mark.parametrize("version", sorted(VERSIONS))
@pytest.mark.parametrize("model", MODELS)
def test_a_model_of_an_earlier_version_loads_and_predicts_as_it_did(version, model, tmp_path):
    folder = FIXTURES / version / model
    assert json.loads((folder / "model.json").read_text())["format_version"] == FORMATS.get(version, "1.0")
    expected = np.load(FIXTURES / version / "predictions.npz")
    loaded = mm.load(folder, generator=GENERATOR)
    omega = expected["omega"]
    got = loaded.steady_state_output(omega) if model == "rom" else loaded.predict(omega)
    np.testing.assert_array_equal(got, expected[model])

    again = loaded.save(tmp_path / "again", references={"generator": "tests:GENERATOR"} if model == "rom" else None)
    assert json.loads((again / "model.json").read_text())["format_version"] == persist.FORMAT_VERSION
    reloaded = mm.load(again, generator=GENERATOR)
    np.testing.assert_array_equal(reloaded.steady_state_output(omega) if model == "rom" else reloaded.predict(omega),
                                  expected[model])


@pytest.fixture(scope="module")
def fitted_today():
    """The fixtures' models, fitted and saved by today's code."""
    data = mm.collect_data(mm.NonlinearSystem(make_fixtures.duffing, make_fixtures.output, 2), make_fixtures.generator,
                           (40.0, 49.0), 300, noise_variance=1e-4, rng=1)
    models = {"m1": mm.PolynomialMoment(degree=3), "m2": mm.KernelMoment(n_repeats=1),
              "m3": mm.NeuralMoment("gelu", **make_fixtures.NEURAL)}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mm.SteadyStateUnknownWarning)  # 9 s of a 9-s orbit: cannot tell
        for model in models.values():
            model.fit(data)
    models["rom"] = mm.ReducedModel(make_fixtures.generator, models["m1"], np.array([1.0, 0.0]))
    return models


@pytest.mark.parametrize("model", MODELS)
def test_the_first_step_changes_nothing_in_a_model_saved_today(model, fitted_today, tmp_path):
    """The 1.0 step fills in only what an older file lacks: today's files have it all."""
    saved = fitted_today[model].save(tmp_path / "today",
                                     references={"generator": "make_fixtures:generator"} if model == "rom" else None)
    metadata = json.loads((saved / "model.json").read_text())
    step = persist.MIGRATIONS["1.0"][1]
    assert step(metadata["class"], metadata["state"]) == metadata["state"]


def test_the_versions_chain_to_the_current_one():
    version, seen = "1.0", []
    while version in persist.MIGRATIONS:
        seen.append(version)
        version = persist.MIGRATIONS[version][0]
    assert version == persist.FORMAT_VERSION and seen == sorted(persist.MIGRATIONS)


def _learned(version: str, model: str) -> dict:
    return json.loads((FIXTURES / version / model / "model.json").read_text())["state"]["learned"]


def test_each_attribute_the_first_step_adds_is_missing_from_some_fixture():
    added = {"m1": ("y_ndim_", "rank_"), "m3": ("y_ndim_", "members_", "ema_decay_", "candidates_")}
    lacking = {key for version in VERSIONS for model, keys in added.items() for key in keys
               if key not in _learned(version, model)}
    assert lacking == {"y_ndim_", "rank_", "members_", "ema_decay_", "candidates_"}


@pytest.mark.parametrize("version", sorted(VERSIONS))
def test_what_an_older_file_lacks_is_what_that_version_trained(version):
    """Each attribute the 1.0 step adds, as that version's fit behaved."""
    for model in ("m1", "m3"):
        learned = _learned(version, model)
        est = mm.load(FIXTURES / version / model)
        if "y_ndim_" not in learned:
            assert est.y_ndim_ == 2  # fitted on a Dataset: predict returns (n, d_y)
        if model == "m1" and "rank_" not in learned:
            assert est.rank_ is None
        if model == "m3" and "members_" not in learned:
            assert len(est.members_) == 1 and est.ensemble_ == est.splits_ == 1
            assert all(np.array_equal(a, b) for a, b in zip(est.members_[0], est.weights_))
        if model == "m3" and "ema_decay_" not in learned:
            assert est.ema_decay_ == 0.0
        if model == "m3" and "candidates_" not in learned:
            best = min(est.trials_, key=lambda trial: trial["val_mse"])
            assert (est.candidates_, est.screen_splits_, est.n_iter_) == (est.ensemble_, 0, best["iterations"])


class RenamedM1(mm.PolynomialMoment):
    """A user's subclass: registered under its own name, its 1.0 files upgraded as its base's."""


def test_a_subclass_file_is_upgraded_as_its_base_class():
    est = mm.load(FIXTURES / "before-y_ndim" / "m1")
    state = est.to_state()
    for key in ("y_ndim_", "rank_"):
        del state["learned"][key]
    upgraded = persist.upgraded("RenamedM1", state, "1.0")
    assert upgraded["learned"]["y_ndim_"] == 2 and upgraded["learned"]["rank_"] is None


def test_a_neural_model_of_format_1_1_gets_the_search_its_keywords_named():
    saved = json.loads((FIXTURES / "before-search" / "m3" / "model.json").read_text())["state"]["params"]
    assert "search" not in saved and saved["tuner"] == "glisr"  # 0.2's flat keywords
    loaded = mm.load(FIXTURES / "before-search" / "m3")
    assert loaded.search == mm.GLISrSearch(space=mm.SearchSpace(layers=(2,), widths=(4,)), budget=3, n_initial=2)
    assert loaded.max_iter == 40 and loaded.best_params_["tuner"] == "glisr"


def test_a_fast_search_saved_with_0_2s_aliases_loads_as_it_trained():
    """0.2 read budget and n_initial with tuner='fast' as n_trainings and n_random (with a warning)."""
    params = {"activation": "gelu", "tuner": "fast", "budget": 12, "n_initial": 6, "layers": {"__tuple__": [2]},
              "widths": {"__tuple__": [8]}, "max_iter": 30, "seed": 0}
    state = persist.upgraded("NeuralMoment", {"params": params, "learned": {}}, "1.1")
    assert state["params"]["search"]["kind"] == "fast"
    assert (state["params"]["search"]["n_trainings"], state["params"]["search"]["n_random"]) == (12, 6)
    assert state["params"]["search"]["space"]["layers"] == [2]


def test_a_neural_model_of_format_2_0_stays_the_papers_network_whatever_the_default(monkeypatch):
    monkeypatch.setattr(mm.NeuralMoment.__init__, "__kwdefaults__",  # a new default architecture
                        mm.NeuralMoment.__init__.__kwdefaults__ | {"architecture": "highway"})
    est = mm.load(FIXTURES / "before-architecture" / "m3")
    assert est.architecture == est.architecture_ == "mlp" and set(est.member_architectures_) == {"mlp"}
    state = est.to_state()
    del state["learned"]
    state["params"].pop("architecture")
    assert persist.upgraded("NeuralMoment", state, "2.0")["params"]["architecture"] == "mlp"  # unfitted too
