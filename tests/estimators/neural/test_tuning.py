"""The neural search as objects: each checks itself, nested parameters reach it, tables and 0.2's keywords read it."""

import pytest

import momentmatch as mm
from momentmatch import persist
from momentmatch.estimators.neural.tuning import (OLD_KEYWORDS, SEARCHES, search_from_keywords, search_from_table,
                                                  search_table)

ONE = mm.Fixed(L=2, n1=4, rho=1.0, lam=1e-6, learning_rate=1e-2)
SMALL = mm.FastSearch(space=mm.SearchSpace(layers=(2, 3), widths=(8,)), n_trainings=10, n_random=5)


def test_nested_parameters_reach_the_search_and_its_space():
    est = mm.NeuralMoment(search=SMALL)
    deep = est.get_params(deep=True)
    assert deep["search"] is SMALL and deep["search__n_trainings"] == 10
    assert deep["search__space__layers"] == (2, 3) and deep["search__space"] == SMALL.space
    assert {k: v for k, v in deep.items() if "__" not in k} == est.get_params(deep=False)
    est.set_params(search__n_trainings=20, search__n_random=12, search__space__widths=(4, 8), max_iter=7)
    assert est.search == mm.FastSearch(space=mm.SearchSpace(layers=(2, 3), widths=(4, 8)), n_trainings=20, n_random=12)
    assert est.max_iter == 7 and SMALL.n_trainings == 10  # the frozen search was replaced, not changed


def test_one_calls_nested_fields_are_checked_together_and_a_bad_one_is_named():
    est = mm.NeuralMoment(search=SMALL)
    est.set_params(search__n_trainings=4, search__n_random=2)  # one after the other, 4 < n_random=5 would fail
    assert (est.search.n_trainings, est.search.n_random) == (4, 2)
    with pytest.raises(mm.ValidationError) as info:
        est.set_params(search__budget=3)  # GLISrSearch's field, not FastSearch's
    assert info.value.loc == ("search", "budget")


def test_clone_and_grid_search_cv_search_over_the_search(lti_data):
    pytest.importorskip("sklearn")
    from sklearn.base import clone
    from sklearn.model_selection import GridSearchCV

    est = mm.NeuralMoment(search=ONE, max_iter=30)
    copy = clone(est)
    assert copy.search == ONE and copy is not est
    grid = {"search": [ONE, mm.Fixed(L=2, n1=8, rho=1.0, lam=1e-6, learning_rate=1e-2)]}
    found = GridSearchCV(est, grid, cv=2).fit(lti_data.omega, lti_data.z[:, 0])
    assert found.best_params_["search"] in grid["search"] and len(found.cv_results_["params"]) == 2
    nested = GridSearchCV(est, {"search__n1": [4, 8]}, cv=2).fit(lti_data.omega, lti_data.z[:, 0])
    assert nested.best_estimator_.search.n1 in (4, 8)


@pytest.mark.parametrize("search", [mm.GLISrSearch(), SMALL, ONE])
def test_a_search_and_its_table_round_trip(search):
    table = search_table(search)
    assert table["kind"] == search.kind and search_from_table(table) == search


@pytest.mark.parametrize("table, loc", [
    ({"kind": "tpe"}, ("kind",)),
    ({"kind": "fast", "budget": 3}, ("budget",)),
    ({"kind": "fast", "space": {"depths": [2]}}, ("space", "depths")),
    ({"kind": "glisr", "space": {"layers": [1]}}, ("space", "layers")),
    ({"kind": "glisr", "budget": 4, "n_initial": 4}, ("n_initial",)),
    ({"kind": "fast", "ensemble": 3, "candidates": 2}, ("candidates",)),
])
def test_a_bad_table_names_its_key(table, loc):
    with pytest.raises(mm.ValidationError) as info:
        search_from_table(table)
    assert info.value.loc == loc


def test_a_saved_model_holds_its_search_and_loads_it(lti_data, tmp_path):
    est = mm.NeuralMoment(search=ONE, max_iter=20).fit(lti_data)
    back = mm.load(est.save(tmp_path / "m"))
    assert back.search == ONE and (back.predict(lti_data.omega) == est.predict(lti_data.omega)).all()
    assert est.to_state()["params"]["search"] == search_table(ONE)


def test_0_2s_keywords_warn_with_the_new_spelling_and_mean_what_they_did():
    with pytest.warns(DeprecationWarning, match=r"the keywords tuner, budget are deprecated since 0\.3\.0 .*write "
                                                r"search=GLISrSearch\(space=SearchSpace\(.*budget=60, n_initial=50"):
        search = mm.NeuralMoment(tuner="glisr", budget=60)._validated()["search"]
    assert search == mm.GLISrSearch(budget=60)
    assert search_from_keywords() == mm.FastSearch()  # 0.2's defaults are 0.3's
    assert search_from_keywords(hyperparameters=dict(L=2, n1=4, rho=1.0, lam=1e-6, eps=1e-2)) == ONE
    with pytest.raises(mm.ValidationError, match="give search=FastSearch"):
        mm.NeuralMoment(search=SMALL, ensemble=2).check_params()


def test_the_keywords_of_0_2_are_listed_once_and_each_is_still_taken():
    import inspect

    assert OLD_KEYWORDS is persist.NEURAL_KEYWORDS_0_2
    assert set(OLD_KEYWORDS) <= set(inspect.signature(mm.NeuralMoment).parameters)
    assert set(SEARCHES) == {"glisr", "fast", "fixed"}
