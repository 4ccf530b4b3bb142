import warnings

import pytest

import momentmatch as mm
from momentmatch.estimators.neural.tuning import search_from_table
from momentmatch.study.config import load_config, load_preset, preset_names

USER = "user_benchmark:lti"


def test_presets():
    assert preset_names() == ["fast", "paper", "quick", "suite"]
    quick, paper, fast = load_preset("quick"), load_preset("paper"), load_preset("fast")
    assert quick.runs == 5 and paper.runs == fast.runs == 51 and fast.benchmarks == paper.benchmarks
    assert fast.methods["m2"] == paper.methods["m2"]
    # The fast tuner's defaults, written out, so that a change of defaults changes the study's hash.
    written = {"kind": "fast", "n_trainings": 45, "ensemble": 1, "splits": 9, "candidates": 3, "screen_splits": 2,
               "ema_decay": 0.9}
    assert fast.methods["m3"] == fast.methods["m4"] == {"search": written}
    default = mm.FastSearch()
    assert {k: getattr(default, k) for k in written if k != "kind"} == {k: v for k, v in written.items() if k != "kind"}
    assert quick.benchmarks == ("s1", "s1-periodic", "s2")
    assert set(quick.methods) == {"m1", "m2", "m3", "m4"}
    assert set(paper.methods) == set(fast.methods) == {"m1", "m1-printed", "m2", "m3", "m4"}
    assert paper.methods["m1-printed"] == fast.methods["m1-printed"] == {"degree": 5}
    assert paper.methods["m3"] == {} and quick.methods["m3"]["search"]["budget"] == 10


#: The presets' configuration hashes before NeuralMoment's default tuner became "fast" (issue 33), and
#: before their m3/m4 tables took the search's form (0.3.0, which hashes a table in 0.2's keys): a change
#: of a library default or of a table's form must not change what a preset means, nor its hash.
PRESET_HASHES = {"quick": "de36306f76def8f49a9ab247c0b8d9725c4af3a876c6fe7da521941077f716f4",
                 "paper": "93b6b16000d3be72ed5946b0ba25150f792b075af08a33c1310ea6ed9237f8ed",
                 "fast": "fda3f22ab5056dafe93e8c6490008dbd99c64f6612fa7eb02d5066cbda872a7b",
                 "suite": "05b5c1944b4ae71007c572b069f97444d6b811ccc09de5567483877248e6ef72"}


@pytest.mark.parametrize("name", sorted(PRESET_HASHES))
def test_the_presets_keep_their_hash_and_meaning_when_a_default_changes(name):
    from momentmatch.methods import get_method

    with warnings.catch_warnings():
        warnings.simplefilter("error", DeprecationWarning)  # the presets are in 0.3's form
        preset = load_preset(name)
        assert preset.hash == PRESET_HASHES[name]
        for key in ("m3", "m4"):
            table = preset.methods[key]
            built = get_method(key).build(table, seed=7)
            # a table without search is the paper's GLIS-r protocol
            expected = search_from_table(table["search"]) if "search" in table else mm.GLISrSearch()
            assert built.search == expected and built.activation == ("gelu" if key == "m3" else "tanh")
            assert built.architecture == "mlp"  # the paper's network, whatever NeuralMoment's default
            assert type(built.search) is (mm.FastSearch if name in ("fast", "suite") else mm.GLISrSearch)
    # Outside a table (momentmatch fit --method m3 without --config) the estimator's own default counts.
    assert get_method("m3").build({}, seed=7, from_table=False).search == mm.FastSearch() == mm.NeuralMoment().search


@pytest.mark.parametrize("name", sorted(PRESET_HASHES))
def test_a_table_in_0_2s_keys_still_builds_and_hashes_as_its_0_3_form_with_a_warning(name):
    from momentmatch.estimators.neural.tuning import keywords_of_table
    from momentmatch.study.config import StudyConfig

    preset = load_preset(name)
    old = {key: keywords_of_table(table) if key in ("m3", "m4") else table for key, table in preset.methods.items()}
    with pytest.warns(DeprecationWarning, match=r"write \[methods\.m3\.search\] with kind = ") if old["m3"] else \
            warnings.catch_warnings():
        again = StudyConfig(name=name, runs=preset.runs, seed=preset.seed, benchmarks=preset.benchmarks, methods=old)
    assert again.hash == preset.hash == PRESET_HASHES[name]


def test_overrides():
    cfg = load_preset("quick").with_overrides(runs=2, benchmarks=["s2"], methods=["m1"], seed=9)
    assert (cfg.runs, cfg.benchmarks, list(cfg.methods), cfg.seed) == (2, ("s2",), ["m1"], 9)
    assert cfg.methods["m1"] == {"degree": 5}  # the preset's parameters are kept
    assert cfg.hash != load_preset("quick").hash


@pytest.mark.parametrize(
    "change, message",
    [
        ({"runs": 0}, "runs: expected an integer >= 1"),
        ({"benchmarks": ["s9"]}, "benchmarks: unknown name 's9'"),
        ({"methods": ["m9"]}, "methods: unknown method 'm9'"),
        ({"seed": -1}, "seed: expected an integer >= 0"),
        ({"benchmarks": []}, "benchmarks: expected at least one"),
    ],
)
def test_override_validation(change, message):
    with pytest.raises(mm.ValidationError, match=message):
        load_preset("quick").with_overrides(**change)


@pytest.mark.parametrize(
    "text, message",
    [
        ('runs = 2\nbenchmarks = ["s2"]\nrusn = 3\n[methods.m1]\n', r"unknown key\(s\) \['rusn'\]"),
        ('runs = "two"\nbenchmarks = ["s2"]\n[methods.m1]\n', "runs: expected an integer >= 1, got 'two'"),
        ('runs = 2\nbenchmarks = ["s2"]\n[methods.m1]\ndegre = 3\n', "methods.m1.degre: not a parameter of PolynomialMoment"),
        ('runs = 2\nbenchmarks = ["s2"]\n[methods.m1]\ndegree = 0\n', "methods.m1.degree: expected an integer >= 1"),
        ('runs = 2\nbenchmarks = ["s2"]\n[methods.m3]\nbudget = 5\nn_initial = 5\n', "methods.m3.n_initial: expected fewer than budget=5"),
        ('runs = 2\nbenchmarks = ["s2"]\n[methods.m3]\nactivation = "relu"\n', "methods.m3.activation: fixed to 'gelu'"),
        ('runs = 2\nbenchmarks = "s2"\n[methods.m1]\n', "benchmarks: expected a list of names"),
        ('benchmarks = ["s2"]\n[methods.m1]\n', r"missing key\(s\) \['runs'\]"),
        ('runs = 2\nbenchmarks = ["nomodule:x"]\n[methods.m1]\n', "cannot import module 'nomodule'"),
        ('runs = 2\nbenchmarks = ["user_benchmark:not_a_benchmark"]\n[methods.m1]\n', "is a int, expected a momentmatch.Benchmark"),
        ('runs = 2\nname = 3\nbenchmarks = ["s2"]\n[methods.m1]\n', "name: expected a string"),
        ("runs = [\n", "not valid TOML"),
    ],
)
def test_config_file_validation(tmp_path, text, message):
    path = tmp_path / "study.toml"
    path.write_text(text)
    with pytest.raises(mm.ValidationError, match=message):
        load_config(path)


def test_config_file_with_a_user_benchmark(tmp_path):
    path = tmp_path / "mine.toml"
    path.write_text(f'runs = 2\nseed = 3\nbenchmarks = ["{USER}"]\n[methods.m1]\ndegree = 2\n')
    cfg = load_config(path)
    assert cfg.name == "mine" and cfg.benchmarks == (USER,) and cfg.methods == {"m1": {"degree": 2}}
    assert mm.benchmarks.get(USER).n_samples == 200


def test_a_missing_config_file_names_the_parameter(tmp_path):
    with pytest.raises(mm.ValidationError, match="path: no such study file"):
        load_config(tmp_path / "nothing.toml")
