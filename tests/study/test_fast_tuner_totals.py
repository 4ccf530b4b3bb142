"""A study table gives the neural search as a [methods.m3.search] table; 0.2's flat keys warn, its aliases are gone."""

import warnings

import pytest

import momentmatch as mm
from momentmatch.methods import get_method
from momentmatch.study.config import load_config

OLD = 'runs = 1\nbenchmarks = ["s2"]\n[methods.m3]\ntuner = "fast"\nlayers = [2]\nwidths = [8]\n'
NEW = ('runs = 1\nbenchmarks = ["s2"]\n[methods.m3.search]\nkind = "fast"\nn_trainings = 12\nn_random = 6\n'
       '[methods.m3.search.space]\nlayers = [2]\nwidths = [8]\n')


def test_budget_with_the_fast_tuner_is_a_one_line_error_naming_the_new_key(tmp_path):
    path = tmp_path / "study.toml"
    path.write_text(OLD + "budget = 12\n")
    with pytest.raises(mm.ValidationError) as info:
        load_config(path)
    assert info.value.loc == ("methods", "m3", "budget") and "\n" not in str(info.value)
    assert "removed in 0.3.0; use search=FastSearch(n_trainings=12)" in str(info.value)


def test_the_search_table_passes_through_without_a_warning(tmp_path):
    path = tmp_path / "study.toml"
    path.write_text(NEW)
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeprecationWarning)
        cfg = load_config(path)
        built = get_method("m3").build(cfg.methods["m3"], seed=0)
    assert built.search == mm.FastSearch(space=mm.SearchSpace(layers=(2,), widths=(8,)), n_trainings=12, n_random=6)


def test_the_old_keys_build_the_same_search_and_hash_with_a_warning_spelled_in_toml(tmp_path):
    old, new = tmp_path / "old.toml", tmp_path / "new.toml"
    old.write_text(OLD + "n_trainings = 12\nn_random = 6\n")
    new.write_text(NEW)
    with pytest.warns(DeprecationWarning, match=r"methods\.m3: the keys tuner, layers, widths, n_trainings, n_random "
                                                r"are deprecated .* write \[methods\.m3\.search\] with kind = 'fast', "
                                                r"n_trainings = 12, n_random = 6, ensemble = 1, splits = 9, "
                                                r"candidates = 3, screen_splits = 2, ema_decay = 0\.9, and "
                                                r"\[methods\.m3\.search\.space\] with layers = \[2\], widths = \[8\]"):
        old_cfg = load_config(old)
        old_built = get_method("m3").build(old_cfg.methods["m3"], seed=0)
    new_cfg = load_config(new)
    assert old_built.search == get_method("m3").build(new_cfg.methods["m3"], seed=0).search
    assert old_cfg.hash == new_cfg.hash  # a study begun in 0.2's keys resumes in 0.3's


def test_a_bad_search_key_is_named_by_its_dotted_path(tmp_path):
    path = tmp_path / "study.toml"
    path.write_text(NEW.replace("n_random = 6", "n_random = 12"))
    with pytest.raises(mm.ValidationError, match=r"methods\.m3\.search\.n_random: expected fewer than n_trainings=12"):
        load_config(path)
    path.write_text(NEW.replace("layers = [2]", "layers = [1]"))
    with pytest.raises(mm.ValidationError) as info:
        load_config(path)
    assert info.value.loc == ("methods", "m3", "search", "space", "layers")


def test_a_table_0_2_read_otherwise_does_not_share_its_hash():
    """0.2's ensemble = 2 screened 4 candidates; FastSearch(ensemble=2) screens its 3: two studies, two hashes."""
    from momentmatch.study.config import StudyConfig

    def config(m3):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)
            return StudyConfig(name="t", runs=1, seed=0, benchmarks=("s2",), methods={"m3": m3})

    old = config({"tuner": "fast", "ensemble": 2})
    new = config({"search": {"kind": "fast", "ensemble": 2}})
    assert get_method("m3").build(old.methods["m3"], 0).search.candidates == 4
    assert get_method("m3").build(new.methods["m3"], 0).search.candidates == 3
    assert old.hash != new.hash  # hashed as written, not in 0.2's keys, which 0.2 read as another search
