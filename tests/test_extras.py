"""The core install: what works without the extras, and the one-line error for what needs one."""

import subprocess
import sys
import textwrap

import pytest

import momentmatch as mm
from momentmatch.extras import EXTRAS, missing_modules, require_extra

#: Makes the extras' modules unimportable, as on a core install: ``pip install momentmatch``.
BLOCK = """
import sys

BLOCKED = {blocked!r}


class NotInstalled:
    tried = []

    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in BLOCKED:
            self.tried.append(name)
            raise ModuleNotFoundError(f"No module named {{name!r}}", name=name)
        return None


sys.meta_path.insert(0, NotInstalled())
"""
EXTRA_MODULES = sorted({m for _, modules in EXTRAS.values() for m in modules})

CORE = """
import os

import numpy as np
import momentmatch as mm
from momentmatch.cli import main
from momentmatch.study import SlurmSettings, StudyConfig, run_study

S = np.array([[0.0, 0.7], [-0.7, 0.0]])
generator = mm.SignalGenerator(lambda w: S @ w, lambda w: w[:1], np.array([1.0, 0.0]))
system = mm.NonlinearSystem(lambda x, u: np.array([x[1], -x[0] - 0.5 * x[0] ** 3 - 0.4 * x[1] + u[0]]),
                            lambda x, u: x[:1], 2)
data = mm.collect_data(system, generator, (40.0, 49.0), 300, noise_variance=1e-4, rng=1)
for estimator in (mm.PolynomialMoment(), mm.KernelMoment(n_repeats=1)):
    estimator.fit(data)
    rom = mm.ReducedModel(generator, estimator, mm.design_delta(generator))
    rom.save(type(estimator).__name__)
    again = mm.load(type(estimator).__name__, generator=generator)
    assert np.array_equal(again.steady_state_output(data.omega), rom.steady_state_output(data.omega))
    print(type(estimator).__name__, "ok")

data.to_csv("lab.csv")
with open("my_plant.py", "w") as fh:
    fh.write("import numpy as np\\nimport momentmatch as mm\\nS = np.array([[0.0, 0.7], [-0.7, 0.0]])\\n"
             "generator = mm.SignalGenerator(lambda w: S @ w, lambda w: w[:1], np.array([1.0, 0.0]))\\n")
assert main(["fit", "lab.csv", "--generator", "my_plant:generator", "--method", "m1", "--out", "model"]) == 0
np.savetxt("omega.csv", data.omega[:5], delimiter=",", header="omega_1,omega_2", comments="")
assert main(["predict", "model", "--omega", "omega.csv", "--out", "y.csv"]) == 0
# Only runtime.configure (the CLI's) looks for JAX, finds it missing and sets nothing; no path tries an import.
assert set(NotInstalled.tried) == {"jax"}, NotInstalled.tried

for loc, call in [(("NeuralMoment.fit",), lambda: mm.NeuralMoment().fit(data)),
                   (("methods", "m3"), lambda: run_study(
                       StudyConfig(name="t", runs=1, seed=0, benchmarks=("s2",), methods={"m3": {}}),
                       "study-m3", workers=1)),
                   (("workers",), lambda: run_study(
                       StudyConfig(name="t", runs=1, seed=0, benchmarks=("s2",), methods={"m1": {}}),
                       "study-2", workers=2)),
                   (("cluster",), lambda: SlurmSettings(jobs=2, memory="1GB"))]:
    try:
        call()
    except ImportError as exc:
        assert isinstance(exc, mm.MissingExtraError) and exc.loc == loc, exc
        print("refused:", exc)
assert not os.path.exists("study-m3") and not os.path.exists("study-2")
assert main(["fit", "lab.csv", "--generator", "my_plant:generator", "--method", "m3", "--out", "m3"]) == 2
"""


def run_without(modules, script: str, cwd) -> subprocess.CompletedProcess:
    """``script`` in a fresh interpreter where ``modules`` cannot be imported."""
    code = BLOCK.format(blocked=set(modules)) + textwrap.dedent(script)
    return subprocess.run([sys.executable, "-c", code], cwd=cwd, capture_output=True, text=True, timeout=300)


def test_the_core_install_fits_simulates_saves_and_serves_m1_and_m2(tmp_path):
    """M1, M2, the reduced model, design_delta, save/load and the CLI's fit/predict with no extra at all."""
    done = run_without(EXTRA_MODULES, CORE, tmp_path)
    assert done.returncode == 0, done.stdout + done.stderr
    lines = done.stdout.splitlines()
    assert lines[:2] == ["PolynomialMoment ok", "KernelMoment ok"]
    neural = ("jax, optax, optuna not installed; the neural extra installs them (for the neural methods M3 and M4): "
              "pip install 'momentmatch[neural]'")
    assert [line for line in lines if line.startswith("refused: ")] == [
        f"refused: NeuralMoment.fit: {neural}",
        f"refused: methods.m3: {neural}",
        "refused: workers: dask, distributed not installed; the study extra installs them (for a study on several "
        "workers or a Dask scheduler; one worker needs none): pip install 'momentmatch[study]'",
        "refused: cluster: dask, distributed, dask_jobqueue not installed; the slurm extra installs them (for a "
        "study on SLURM): pip install 'momentmatch[slurm]'",
    ]
    assert f"momentmatch: error: --method: {neural}" in done.stderr.splitlines()
    assert "Traceback" not in done.stderr


def test_every_extra_is_installed_for_the_tests():
    """make test installs the test extra, which holds all of them: none of the suite's tests skips for one."""
    assert {extra: missing_modules(extra) for extra in EXTRAS} == {extra: [] for extra in EXTRAS}
    require_extra("neural", "here")


def test_one_missing_module_is_named_alone(monkeypatch):
    monkeypatch.setitem(sys.modules, "optuna", None)  # as Python marks a module that is not there
    with pytest.raises(mm.MissingExtraError, match=r"^NeuralMoment.fit: optuna not installed; the neural extra "
                                                   r"installs it .*: pip install 'momentmatch\[neural\]'$") as caught:
        require_extra("neural", "NeuralMoment.fit")
    assert caught.value.extra == "neural" and isinstance(caught.value, ImportError)
