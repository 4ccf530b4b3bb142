"""The fit report of ``momentmatch fit``: the data and the moment, the residuals, and the tuning.

It reads an estimator and a :class:`~momentmatch.Dataset` by their attributes
only, so that the pages import nothing above them.
"""

from __future__ import annotations

import html
import warnings
from pathlib import Path
from typing import Any, Mapping, Optional

import numpy as np

from ..errors import ValidationError
from .skeleton import figure_section, pyplot, write_page

#: The files of ``fit_report.html`` and its figures; a fit with ``overwrite`` replaces
#: them all, so that no figure of an earlier fit is left beside the new report.
REPORT_FILES = ("fit_report.html", "fit_moment.png", "fit_residuals.png", "fit_cv.png", "fit_trials.png")


def write_fit_report(folder: Path, estimator, data, method: str, label: str, source: str,
                     shown_as: Optional[Path] = None) -> Path:
    """``fit_report.html`` with PNG figures: the data and the moment, the residuals, and the tuning.

    Parameters
    ----------
    folder : Path
        Where the page and its figures go (:data:`REPORT_FILES`).
    estimator : MomentEstimator
        Fitted on ``data``.
    data : Dataset
    method, label : str
        The method's key (``"m2"``) and its label, for the page's title.
    source : str
        The data's file names.
    shown_as : Path, optional
        The folder the report names for ``momentmatch.load`` (default ``folder``).
    """
    plt = pyplot()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # on its own data the moment is not extrapolated; nothing to tell
        try:
            y_hat, std = estimator.predict(data.omega, return_std=True)
            band = "<li>shaded: the nominal 95% band of the reduced model's steady-state output, W_hat +- 1.96 std</li>"
        except ValidationError as exc:  # one network, or a model saved without what the band needs
            y_hat, std = estimator.predict(data.omega), None
            band = f"<li>no band: {html.escape(str(exc))}</li>"
    y_hat = y_hat.reshape(data.n_samples, -1)
    figures = {"fit_moment.png": "The data z and the estimated moment along them, with its 95% band",
               "fit_residuals.png": "Residuals z - W_hat(w), and the band's half-width around 0"}
    fig, axes = plt.subplots(data.n_outputs, 1, figsize=(9, 2.6 * data.n_outputs), squeeze=False)
    for j, ax in enumerate(axes[:, 0]):
        ax.plot(data.t, data.z[:, j], ".", ms=2, color="0.6", label=f"z_{j + 1} (data)")
        if std is not None:
            half = 1.96 * std.reshape(data.n_samples, -1)[:, j]
            ax.fill_between(data.t, y_hat[:, j] - half, y_hat[:, j] + half, color="#1f4e9c", alpha=0.25, lw=0,
                            label="95% band")
        ax.plot(data.t, y_hat[:, j], color="#1f4e9c", lw=1.2, label=f"W_hat_{j + 1}")
        ax.set_ylabel(data.label(f"z_{j + 1}"))
        ax.legend(loc="upper right", fontsize=8)
    axes[-1, 0].set_xlabel(data.label("t"))
    fig.tight_layout()
    fig.savefig(folder / "fit_moment.png", dpi=110)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(9, 2.6))
    if std is not None:  # the band's half-width around 0: where W may lie, against the noise around it
        for j, half in enumerate((1.96 * std.reshape(data.n_samples, -1)).T):
            ax.fill_between(data.t, -half, half, color=f"C{j}", alpha=0.3, lw=0,
                            label="95% band of W_hat" if j == 0 else None)
        ax.legend(loc="upper right", fontsize=8)
    ax.plot(data.t, data.z - y_hat, ".", ms=2)
    ax.set_xlabel(data.label("t"))
    unit = {data.units.get(f"z_{j + 1}") for j in range(data.n_outputs)}
    ax.set_ylabel("z - W_hat" + (f" [{unit.pop()}]" if len(unit) == 1 and None not in unit else ""))
    fig.tight_layout()
    fig.savefig(folder / "fit_residuals.png", dpi=110)
    plt.close(fig)
    if getattr(estimator, "cv_results_", None):  # empty when the grid has one point: nothing to plot
        figures["fit_cv.png"] = "Cross-validation error over (sigma, gamma)"
        _cv_figure(plt, folder / "fit_cv.png", estimator.cv_results_)
    if hasattr(estimator, "trials_"):
        figures["fit_trials.png"] = "Validation MSE of the trials, and the best so far"
        _trials_figure(plt, folder / "fit_trials.png", estimator.trials_)
    rms = float(np.sqrt(np.mean((data.z - y_hat) ** 2)))
    esc = html.escape
    items = "".join(f"<li>{esc(k)}: {esc(str(v))}</li>" for k, v in estimator.best_params_.items())
    images = "".join(figure_section(name, title) for name, title in figures.items())
    verdict = getattr(estimator, "steady_state_", None)
    steady = f"<li>steady state: {esc(verdict['reason'])}</li>" if verdict else ""
    if verdict and len(verdict.get("experiments", ())) > 1:
        each = "".join(f"<li>experiment {e['experiment']} (t from {e['t_start']!r} to {e['t_end']!r}): "
                       f"{e['verdict']}, {e['pairs']} pairs</li>" for e in verdict["experiments"])
        steady += f"<li>steady state per experiment:<ul>{each}</ul></li>"
    return write_page(folder / "fit_report.html", f"momentmatch fit: {method} on {source}", f"""<h1>{esc(label)} on {esc(source)}</h1>
<p>{esc(repr(estimator))}</p>
<ul><li>samples: {data.n_samples}, d_omega = {data.d_omega}, outputs: {data.n_outputs}</li>
<li>RMS residual: {rms:.4g}</li>{band}{items}{steady}</ul>
<p>Load it with <code>momentmatch.load("{esc(str(shown_as or folder))}")</code>.</p>
{images}""")


def _cv_figure(plt, path: Path, cv: Mapping[str, Any]) -> None:
    sigmas, gammas, grid = (np.asarray(cv[k], dtype=float) for k in ("sigma", "gamma", "mean_mse"))
    fig, ax = plt.subplots(figsize=(7, 4))
    image = ax.pcolormesh(np.log10(gammas), np.log10(sigmas), np.log10(grid), shading="nearest")
    fig.colorbar(image, ax=ax, label="log10 CV mean MSE")
    ax.set_xlabel("log10 gamma")
    ax.set_ylabel("log10 sigma")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _trials_figure(plt, path: Path, trials: list) -> None:
    mse = np.array([t["val_mse"] for t in trials], dtype=float)
    fig, ax = plt.subplots(figsize=(7, 3.2))
    ax.semilogy(np.arange(1, mse.size + 1), mse, ".", label="trial")
    ax.semilogy(np.arange(1, mse.size + 1), np.fmin.accumulate(mse), "-", label="best so far")
    ax.set_xlabel("trial")
    ax.set_ylabel("validation MSE")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
