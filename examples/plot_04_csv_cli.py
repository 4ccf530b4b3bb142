"""
Measured CSV data through ``momentmatch fit`` and ``predict``
=============================================================

A lab records the generator's state and the plant's output in a CSV file with the
header ``t,omega_1,...,omega_d,z_1,...,z_m``, the format that
:meth:`momentmatch.Dataset.to_csv` writes. The command line fits a moment to it,
with the generator taken from the user's module, and predicts the steady-state
output at other generator states. Here a simulated Duffing oscillator stands in
for the lab.
"""

import os
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import momentmatch as mm

workdir = tempfile.TemporaryDirectory()
folder = Path(workdir.name)

# %%
# The user's module names the generator, so that ``--generator my_plant:generator``
# can import it: the CLI never evaluates code from the command line itself.
(folder / "my_plant.py").write_text(textwrap.dedent("""
    import numpy as np
    import momentmatch as mm

    S = np.array([[0.0, 0.7], [-0.7, 0.0]])

    def s(w):
        return S @ w

    def l(w):
        return w[:1]

    generator = mm.SignalGenerator(s, l, [1.0, 0.0])
    plant = mm.NonlinearSystem(lambda x, u: np.array([x[1], -x[0] - 0.5 * x[0] ** 3 - 0.4 * x[1] + u[0]]),
                               lambda x, u: x[:1], 2)
"""))
sys.path.insert(0, str(folder))
import my_plant  # noqa: E402

data = mm.collect_data(my_plant.plant, my_plant.generator, (40.0, 58.0), 800, noise_variance=1e-4, rng=0)
data.to_csv(folder / "lab.csv")
print((folder / "lab.csv").read_text().splitlines()[:3])

# %%
# ``fit`` checks the file (the times, omega against the generator's flow), fits M2
# and, with ``--delta design``, saves the reduced model too. Its one-line summary
# and an HTML report go with the model.
env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(folder), os.environ.get("PYTHONPATH", "")]))


def momentmatch(*args):
    done = subprocess.run([sys.executable, "-m", "momentmatch", *args], cwd=folder, env=env,
                          capture_output=True, text=True)
    print(done.stdout + done.stderr)
    done.check_returncode()


momentmatch("fit", "lab.csv", "--generator", "my_plant:generator", "--method", "m2", "--delta", "design",
            "--out", "model")
print(sorted(p.name for p in (folder / "model").iterdir()))

# %%
# ``predict`` maps generator states, here a whole period of the orbit, to
# ``W_hat(w)``.
theta = np.linspace(0.0, 2 * np.pi, 100)
states = np.column_stack((np.cos(theta), -np.sin(theta)))
np.savetxt(folder / "states.csv", states, delimiter=",", header="omega_1,omega_2", comments="")
momentmatch("predict", "model", "--omega", "states.csv", "--out", "y.csv")
predicted = np.loadtxt(folder / "y.csv", delimiter=",", skiprows=1)

fig, ax = plt.subplots(figsize=(8, 3.5))
ax.plot(np.arctan2(-data.omega[:, 1], data.omega[:, 0]) % (2 * np.pi), data.z[:, 0], ".", ms=3, color="0.6",
        label="lab.csv")
ax.plot(theta, predicted[:, -1], color="C0", label="momentmatch predict")
ax.set(xlabel="phase of w [rad]", ylabel="y")
ax.legend(loc="upper right")
fig.tight_layout()
workdir.cleanup()
