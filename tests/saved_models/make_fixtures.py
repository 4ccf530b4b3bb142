"""Write the saved-model fixtures of one earlier version of momentmatch, with that version's code.

Each folder ``<label>/`` holds the models that version saved (M1, M2, M3 and a
reduced model of M1) and ``predictions.npz``: each model's prediction on
:data:`OMEGA`, made by the same code, which a load by today's code must give
again (tests/test_persist_migrations.py). Run it with an earlier commit's
package on the path, from a worktree of that commit::

    git worktree add /tmp/mm-old COMMIT
    PYTHONPATH=/tmp/mm-old/src python tests/saved_models/make_fixtures.py tests/saved_models/LABEL

It uses only the API every saved version has: ``collect_data``, the estimators'
``fit``, ``predict`` and ``save``, and ``ReducedModel``.
"""

import inspect
import sys
from pathlib import Path

import numpy as np

import momentmatch as mm

S = np.array([[0.0, 0.7], [-0.7, 0.0]])
#: The query states: on the data's orbit, radius 1.
OMEGA = np.column_stack((np.cos(np.linspace(0.0, 6.0, 25)), np.sin(np.linspace(0.0, 6.0, 25))))
#: A small neural search, in the keywords each version has (the others are left out).
NEURAL = {"layers": (2,), "widths": (4,), "max_iter": 40, "budget": 3, "n_initial": 2, "tuner": "glisr",
          "n_threads": 1}


def s(w):
    return S @ w


def l(w):
    return w[:1]


def duffing(x, u):
    return np.array([x[1], -x[0] - 0.5 * x[0] ** 3 - 0.4 * x[1] + u[0]])


def output(x, u):
    return x[:1]


#: Module-level, so that the reduced model's reference ``make_fixtures:generator`` resolves.
generator = mm.SignalGenerator(s, l, np.array([1.0, 0.0]))


def main(out: Path) -> None:
    system = mm.NonlinearSystem(duffing, output, 2)
    data = mm.collect_data(system, generator, (40.0, 49.0), 300, noise_variance=1e-4, rng=1)
    accepted = inspect.signature(mm.NeuralMoment).parameters
    models = {
        "m1": mm.PolynomialMoment(degree=3),
        "m2": mm.KernelMoment(n_repeats=1),
        "m3": mm.NeuralMoment("gelu", **{k: v for k, v in NEURAL.items() if k in accepted}),
    }
    out.mkdir(parents=True)
    predictions = {}
    for name, model in models.items():
        model.fit(data)
        model.save(out / name)
        predictions[name] = model.predict(OMEGA)
    rom = mm.ReducedModel(generator, models["m1"], np.array([1.0, 0.0]))
    rom.save(out / "rom", references={"generator": "make_fixtures:generator"})
    predictions["rom"] = rom.steady_state_output(OMEGA)
    np.savez(out / "predictions.npz", omega=OMEGA, **predictions)


if __name__ == "__main__":
    main(Path(sys.argv[1]))
