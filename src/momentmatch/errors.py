"""Exception and warning classes of momentmatch.

Every error the package raises derives from :class:`MomentMatchError`. Bad user
input raises :class:`ValidationError`, which is also a :class:`ValueError`.
"""

from __future__ import annotations

import functools
import inspect
import os
import sys
import warnings

#: The package's folder: frames of files below it are the library's, the others the user's.
_PACKAGE_DIR = os.path.dirname(os.path.abspath(__file__)) + os.sep

#: A location's parts: a parameter, key or column by name, an entry by its index.
Loc = tuple  # of str and int


def dotted(loc: Loc) -> str | None:
    """A location as one name: ``("methods", "m2", "n_folds")`` -> ``"methods.m2.n_folds"``, ``("omega", 3)`` -> ``"omega[3]"``.

    None for the empty location.
    """
    text = ""
    for part in loc:
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else part)
    return text or None


def python_spelling(name: str, value) -> str:
    """A setting as Python code writes it: ``decimal=','``, ``trajectory_rtol=None``."""
    return f"{name}={value!r}"


class MomentMatchError(Exception):
    """Base class of all momentmatch errors.

    Its message is composed from its parts, ``"source: loc: problem; advice"``,
    each where given: a caller that needs one of them (the command line, a
    configuration file's reader) reads the attribute, and never parses the text.

    Parameters
    ----------
    loc : str, int or tuple, optional
        Where the error is: the parameter, key or column at fault, as a path,
        ``("methods", "m2", "n_folds")`` or ``("omega", 3)``, as pydantic's
        ``loc``; a str or an int alone is a path of one. Given one argument only,
        it is the problem, with no location.
    problem : str
        What was wrong, and what was expected.
    source : str, optional
        What the error was found in, ahead of the location: a file, a line.
    advice : str, optional
        How to set it right, the message's end with its own leading punctuation,
        and ``{name}`` where a parameter of ``settings`` goes:
        ``"; read it with {decimal}"``.
    settings : mapping, optional
        The parameters that ``advice`` names, and the value each would take. The
        message spells them as Python does (``decimal=','``); the command line
        spells them as its flags (:meth:`message`).

    Attributes
    ----------
    loc : tuple
        Of str and int.
    problem, source, advice, settings
        As given.
    field : str or None
        ``loc`` as one dotted name (``errors.dotted``), kept from 0.2 until 0.4.0,
        with a ``DeprecationWarning``; read ``loc``.

    Examples
    --------
    >>> import momentmatch as mm
    >>> exc = mm.ValidationError("n_folds", "expected an integer >= 2, got 1").at("methods", "m2")
    >>> exc.loc, str(exc)
    (('methods', 'm2', 'n_folds'), 'methods.m2.n_folds: expected an integer >= 2, got 1')
    >>> try:
    ...     mm.benchmarks.get("s3")
    ... except mm.MomentMatchError as exc:                    # every error of the package
    ...     print(type(exc).__name__, exc.loc)
    ValidationError ('benchmark',)
    """

    def __init__(self, *args, source: str | None = None, advice: str | None = None, settings=None):
        if len(args) > 2:
            raise TypeError(f"{type(self).__name__} takes (problem) or (loc, problem), got {len(args)} arguments")
        loc, problem = args if len(args) == 2 else ((), args[0] if args else "")
        self.loc: Loc = (loc,) if isinstance(loc, (str, int)) else tuple(loc)
        self.problem, self.source, self.advice = problem, source, advice
        self.settings = dict(settings or {})
        super().__init__(self.message())

    @property
    def field(self) -> str | None:
        warnings.warn("MomentMatchError.field is deprecated and will be removed in 0.4.0; read loc, a tuple "
                      "(dotted(exc.loc) is the same string)", DeprecationWarning, stacklevel=2)
        return dotted(self.loc)

    def message(self, loc_name: str | None = None, spelling=python_spelling) -> str:
        """The message, with ``loc_name`` for the location (a flag) and settings spelled by ``spelling``."""
        parts = (self.source, loc_name or dotted(self.loc), self.problem)
        text = ": ".join(part for part in parts if part)
        if self.advice:
            text += self.advice.format(**{name: spelling(name, value) for name, value in self.settings.items()})
        return text

    def at(self, *prefix) -> "MomentMatchError":
        """This error one level down: its location with ``prefix`` in front, ``("methods", "m2")`` + ``loc``."""
        return self._replaced(loc=tuple(prefix) + self.loc)

    def within(self, source: str) -> "MomentMatchError":
        """This error as found in ``source`` (a file): ``source`` leads its message."""
        return self._replaced(source=source if self.source is None else f"{source}: {self.source}")

    def _replaced(self, **parts) -> "MomentMatchError":
        # Rebuilt, not copied: its class stays as it is (NotFittedError's scikit-learn twin too).
        error = type(self).__new__(type(self))
        vars(error).update(vars(self), **parts)
        _init_base(error, (error.message(),))
        return error

    def __reduce__(self):  # keeps the parts across pickling (Dask sends errors between processes)
        return (_rebuild, (type(self), self.args, dict(vars(self))))


def _rebuild(cls: type, args: tuple, attributes: dict) -> "MomentMatchError":
    error = cls.__new__(cls)
    _init_base(error, args)
    vars(error).update(attributes)
    return error


def _init_base(error: "MomentMatchError", args: tuple) -> None:
    # ImportError (MissingExtraError's base) keeps its message in .msg, set by its own __init__.
    (ImportError if isinstance(error, ImportError) else Exception).__init__(error, *args)


class ValidationError(MomentMatchError, ValueError):
    """Invalid user input; the message names where it is (``loc``) and what was expected.

    Examples
    --------
    >>> import momentmatch as mm
    >>> try:
    ...     mm.fit_index([1.0, 2.0], [1.0])
    ... except mm.ValidationError as exc:                     # also a ValueError
    ...     print(isinstance(exc, ValueError), exc.loc)
    True ('y_hat',)
    """


class StudyNotFound(ValidationError):
    """A folder that should hold a study holds none (no results store); ``folder`` names it.

    Examples
    --------
    >>> import tempfile
    >>> import momentmatch as mm
    >>> from momentmatch.study.store import ResultStore
    >>> with tempfile.TemporaryDirectory() as empty:
    ...     try:
    ...         ResultStore.open_existing(empty)          # what momentmatch status and report open
    ...     except mm.StudyNotFound as exc:
    ...         print(exc.loc, exc.folder == empty)
    ('folder',) True
    """

    def __init__(self, problem: str, folder: str):
        super().__init__("folder", problem)
        self.folder = folder


class FolderNotEmpty(ValidationError):
    """A folder to write a model in holds files already, and overwriting was not asked for.

    Attributes
    ----------
    folder : str
        The folder.
    entries : list of str
        The names it holds, sorted, so that a caller (the command line) can word its
        own advice without parsing the message.
    """

    def __init__(self, loc, problem: str, folder: str, entries: list[str]):
        super().__init__(loc, problem)
        self.folder = folder
        self.entries = entries


class ObjectNeeded(ValidationError):
    """A saved model needs an object that its file cannot hold and its caller did not pass.

    Attributes
    ----------
    loc : ("generator",) or ("delta",)
        The role of the object: the keyword of ``load`` that supplies it.
    references : tuple of str
        The ``module:attribute`` references the file names for it (importing them
        needs ``allow_imports=True``); empty when it was made of lambdas or local
        functions, which a file cannot refer to.
    saved_type : str or None
        The type of the object that could not be referred to, where ``references`` is empty.

    A caller other than Python (the command line) words its own advice from these.
    """

    def __init__(self, role: str, problem: str, references: tuple[str, ...] = (), saved_type: str | None = None):
        super().__init__(role, problem)
        self.references = tuple(references)
        self.saved_type = saved_type


class TrajectoryMismatch(ValidationError):
    """omega does not follow the generator given (:mod:`momentmatch.trajectory_check`).

    Its location is ``omega``; its advice names ``trajectory_rtol``, which turns
    the check off, and the command line spells it as its flag.

    Parameters
    ----------
    diagnosis : str
        The mismatch and its likely cause.
    """

    #: How to turn the check off, ``{trajectory_rtol}`` spelled by the caller.
    ADVICE = "; if omega is measured with noise, {trajectory_rtol} skips this check"

    def __init__(self, diagnosis: str):
        super().__init__("omega", diagnosis, advice=self.ADVICE, settings={"trajectory_rtol": None})


class NotFittedError(ValidationError, AttributeError):
    """An estimator was used before ``fit``.

    Also an :class:`AttributeError`, as scikit-learn's ``NotFittedError`` is: a
    learned attribute that a property computes (``best_params_``,
    ``n_features_in_``) raises it before ``fit``, and ``hasattr`` then says False,
    as it does for the learned attributes that ``fit`` sets.

    Examples
    --------
    >>> import numpy as np
    >>> import momentmatch as mm
    >>> mm.KernelMoment().predict(np.zeros((1, 2)))
    Traceback (most recent call last):
        ...
    momentmatch.errors.NotFittedError: KernelMoment: ...
    """


class MissingExtraError(MomentMatchError, ImportError):
    """A part of the package was used whose optional dependencies are not installed.

    Also an :class:`ImportError`, which is what it stands for. The message gives
    the install line.

    Parameters
    ----------
    loc : str or tuple
        Who needs them: ``"NeuralMoment.fit"``, ``("methods", "m3")``.
    problem : str
        ``"modules not installed; ... pip install 'momentmatch[extra]'"``.
    extra : str
        The extra of pyproject.toml that installs them (``momentmatch.extras.EXTRAS``).

    Attributes
    ----------
    extra : str
        That extra's name, e.g. ``"neural"``.

    Examples
    --------
    >>> import momentmatch as mm
    >>> exc = mm.MissingExtraError("NeuralMoment.fit", "jax not installed", extra="neural")
    >>> isinstance(exc, ImportError), exc.loc, exc.extra
    (True, ('NeuralMoment.fit',), 'neural')
    """

    def __init__(self, loc, problem: str, extra: str):
        super().__init__(loc, problem)
        self.extra = extra


def not_fitted_error(message: str) -> NotFittedError:
    """A :class:`NotFittedError`; also scikit-learn's ``NotFittedError`` once scikit-learn is imported.

    So ``except sklearn.exceptions.NotFittedError`` catches it, as scikit-learn's
    model selection and estimator checks expect, while momentmatch never imports
    scikit-learn itself (code that can name scikit-learn's class has imported it).
    """
    sklearn_exceptions = sys.modules.get("sklearn.exceptions")
    if sklearn_exceptions is None:
        return NotFittedError(message)
    return _also_sklearns(sklearn_exceptions.NotFittedError)(message)


@functools.lru_cache(maxsize=None)
def _also_sklearns(sklearn_not_fitted: type) -> type:
    def __reduce__(self):  # pickled (to another process) as the plain class, which is importable
        return NotFittedError, self.args

    return type("NotFittedError", (NotFittedError, sklearn_not_fitted),
                {"__module__": __name__, "__doc__": NotFittedError.__doc__, "__reduce__": __reduce__})


class SimulationError(MomentMatchError, RuntimeError):
    """The ODE solver failed; the message gives the time reached and the solver's message.

    Examples
    --------
    >>> import numpy as np
    >>> import momentmatch as mm
    >>> gen = mm.SignalGenerator(lambda w: np.array([-w[1], w[0]]), lambda w: w[:1], [1.0, 0.0])
    >>> blows_up = mm.NonlinearSystem(lambda x, u: x**2 + u, lambda x, u: x, 1)     # finite escape time
    >>> try:
    ...     mm.simulate(blows_up, gen, np.linspace(0.0, 10.0, 11), x0=[2.0])
    ... except mm.SimulationError as exc:
    ...     print(exc.t_reached < 10.0)
    True
    """

    def __init__(self, problem: str, t_reached: float | None = None):
        super().__init__(problem)
        self.t_reached = t_reached


class DivergenceError(SimulationError):
    """A reduced model's state left its bound or became non-finite.

    Examples
    --------
    >>> import numpy as np
    >>> import momentmatch as mm
    >>> S = np.array([[0.0, 1.0], [-1.0, 0.0]])
    >>> gen = mm.SignalGenerator(lambda w: S @ w, lambda w: w[:1], [1.0, 0.0])
    >>> plant = mm.NonlinearSystem(lambda x, u: -x + u, lambda x, u: x, 1)
    >>> moment = mm.PolynomialMoment().fit(mm.collect_data(plant, gen, (20.0, 40.0), 200))
    >>> rom = mm.ReducedModel(gen, moment, mm.ConstantDelta([-1.0, 0.0]))   # not attractive
    >>> t = np.linspace(0.0, 100.0, 101)
    >>> try:
    ...     rom.simulate(t, np.cos(t), xi0=[1.0, 0.1], bound=1e3)
    ... except mm.DivergenceError as exc:
    ...     print(isinstance(exc, mm.SimulationError))
    True
    """


class MomentMatchWarning(UserWarning):
    """Base class of the package's warnings: ``warnings.simplefilter("ignore", MomentMatchWarning)`` silences them all.

    Examples
    --------
    >>> import warnings
    >>> import momentmatch as mm
    >>> issubclass(mm.ExtrapolationWarning, mm.MomentMatchWarning), issubclass(mm.MomentMatchWarning, UserWarning)
    (True, True)
    >>> with warnings.catch_warnings():
    ...     warnings.simplefilter("ignore", mm.MomentMatchWarning)   # silences every warning of the package
    ...     warnings.warn("outside the data", mm.ExtrapolationWarning)
    """


class GridBoundaryWarning(MomentMatchWarning):
    """A hyperparameter chosen by cross-validation lies on the edge of its grid.

    Examples
    --------
    >>> import warnings
    >>> import numpy as np
    >>> import momentmatch as mm
    >>> S = np.array([[0.0, 1.0], [-1.0, 0.0]])
    >>> gen = mm.SignalGenerator(lambda w: S @ w, lambda w: w[:1], [1.0, 0.0])
    >>> linear = mm.NonlinearSystem(lambda x, u: -x + u, lambda x, u: x, 1)
    >>> data = mm.collect_data(linear, gen, (20.0, 40.0), 200, noise_variance=1e-4, rng=0)
    >>> with warnings.catch_warnings(record=True) as caught:
    ...     warnings.simplefilter("always")
    ...     _ = mm.KernelMoment(sigmas=[0.1, 0.3, 1.0], n_repeats=1).fit(data)
    >>> [w.category.__name__ for w in caught]                 # a linear moment wants a wider kernel
    ['GridBoundaryWarning']
    """


class ExtrapolationWarning(MomentMatchWarning):
    """A moment was evaluated far from the data it was fitted on; the message gives the share.

    Examples
    --------
    >>> import warnings
    >>> import numpy as np
    >>> import momentmatch as mm
    >>> S = np.array([[0.0, 1.0], [-1.0, 0.0]])
    >>> gen = mm.SignalGenerator(lambda w: S @ w, lambda w: w[:1], [1.0, 0.0])
    >>> plant = mm.NonlinearSystem(lambda x, u: -x - x**3 + u, lambda x, u: x, 1)
    >>> est = mm.PolynomialMoment().fit(mm.collect_data(plant, gen, (20.0, 40.0), 200))
    >>> with warnings.catch_warnings(record=True) as caught:
    ...     warnings.simplefilter("always")
    ...     _ = est.predict(3.0 * np.column_stack((np.cos(np.arange(20)), np.sin(np.arange(20)))))
    >>> [w.category.__name__ for w in caught]                 # an orbit three times the data's
    ['ExtrapolationWarning']
    """


class SteadyStateWarning(MomentMatchWarning):
    """``fit`` was given data that still hold a transient: the moment (6) is a steady-state quantity.

    At steady state the output depends on the generator's state alone, so two
    samples at the same state on different passes of the orbit agree up to noise;
    the message gives how far they differ, against the noise level, and where the
    transient is seen (docs/design.md, "The steady-state test"). Each experiment
    of a Dataset is judged on its own, and the message names each one that holds a
    transient or cannot be judged, with its time span. Data that cannot tell give
    the subclass :class:`SteadyStateUnknownWarning` instead.

    Examples
    --------
    >>> import warnings
    >>> import numpy as np
    >>> import momentmatch as mm
    >>> S = np.array([[0.0, 1.0], [-1.0, 0.0]])
    >>> gen = mm.SignalGenerator(lambda w: S @ w, lambda w: w[:1], [1.0, 0.0])
    >>> slow = mm.NonlinearSystem(lambda x, u: -0.1 * x + u, lambda x, u: x, 1)
    >>> early = mm.collect_data(slow, gen, (0.0, 20.0), 400, noise_variance=1e-6, x0=[3.0], rng=0)
    >>> with warnings.catch_warnings(record=True) as caught:
    ...     warnings.simplefilter("always")
    ...     est = mm.PolynomialMoment().fit(early)              # the transient has not died out
    >>> [w.category.__name__ for w in caught], est.steady_state_["verdict"]
    (['SteadyStateWarning'], 'transient')
    """


class SteadyStateUnknownWarning(SteadyStateWarning):
    """``fit`` cannot tell whether the data are at steady state: no state is visited twice.

    Data that pass no generator state twice (less than one pass of the orbit, and
    no other experiment through the same states) fit any transient into the
    moment, so the test cannot judge them; the message names each experiment that
    cannot be judged, with its time span, and ``steady_state_`` keeps the
    verdict "unknown". A subclass of :class:`SteadyStateWarning`, so that a user
    (or a benchmark) whose data are known to be at steady state can filter this one
    alone. ``fit(X, y)`` has no times, tests nothing and stays silent.

    Examples
    --------
    >>> import warnings
    >>> import numpy as np
    >>> import momentmatch as mm
    >>> S = np.array([[0.0, 1.0], [-1.0, 0.0]])
    >>> gen = mm.SignalGenerator(lambda w: S @ w, lambda w: w[:1], [1.0, 0.0])
    >>> plant = mm.NonlinearSystem(lambda x, u: -x - x**3 + u, lambda x, u: x, 1)
    >>> short = mm.collect_data(plant, gen, (20.0, 24.0), 200)    # less than one period of 6.28 s
    >>> with warnings.catch_warnings(record=True) as caught:
    ...     warnings.simplefilter("always")
    ...     est = mm.PolynomialMoment().fit(short)
    >>> [w.category.__name__ for w in caught], est.steady_state_["verdict"]
    (['SteadyStateUnknownWarning'], 'unknown')
    >>> with warnings.catch_warnings():
    ...     warnings.simplefilter("error")
    ...     warnings.simplefilter("ignore", mm.SteadyStateUnknownWarning)   # known to be steady
    ...     _ = mm.PolynomialMoment().fit(short)
    """


def warn(message: str, category: type[Warning]) -> None:
    """Issue ``warnings.warn(message, category)`` attributed to the user's line.

    The warning points at the first frame, walking up the stack, whose file lies
    outside the momentmatch package, so it names the user's call wherever inside
    the package it was raised (``estimator.predict``, or ``ReducedModel.simulate``
    calling it), and no call site counts frames. Python 3.12's
    ``warnings.warn(skip_file_prefixes=...)`` does this itself; the package
    supports Python 3.11, which lacks it, hence the walk (as pandas'
    ``find_stack_level``).
    """
    frame = inspect.currentframe()
    level = 1  # warnings.warn's stacklevel of the frame `frame`: 1 is this function
    while frame is not None and os.path.abspath(frame.f_code.co_filename).startswith(_PACKAGE_DIR):
        frame = frame.f_back
        level += 1
    del frame  # a frame refers to its locals, this one included: break the cycle
    warnings.warn(message, category, stacklevel=level)
