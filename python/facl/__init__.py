"""facl from Python: the engine in-process with NumPy results, learned controllers as
functions, and the games as batched Gymnasium and PettingZoo environments (``facl.envs``).

Every call is the library call the command line makes: ``run`` is ``facl run``, with the same
task files, the same ``set=`` keys and the same errors (``facl.errors``), and the same bytes.
"""

import json

import numpy as np

from . import _facl
from .errors import (
    ArgumentError,
    ConfigError,
    FaclError,
    FileError,
    GpuError,
    Interrupted,
    RunError,
)

__version__ = _facl.__version__
__all__ = [
    "run", "experiment", "sweep", "transfer", "Controller", "Trials", "RunResult",
    "ExperimentResult", "SweepResult", "bundled_tasks", "FaclError", "ConfigError",
    "ArgumentError", "FileError", "RunError", "GpuError", "Interrupted",
]

bundled_tasks = _facl.bundled_tasks


class Trials:
    """The trials of one task trained together: ``episodes`` (``{column: array}`` in
    ``episodes.csv``'s order), ``weights`` (``{learner: {"actor", "critic": [trials, rules]}}``),
    ``dataframe()`` and ``save(dir)``."""

    def __init__(self, native):
        self._native = native
        self._episodes = None
        self._weights = None

    @property
    def learners(self):
        return self._native.learners

    @property
    def episodes(self):
        if self._episodes is None:
            self._episodes = self._native.episodes()
        return self._episodes

    @property
    def weights(self):
        if self._weights is None:
            self._weights = self._native.weights()
        return self._weights

    def dataframe(self):
        """The episodes as a pandas DataFrame (needs pandas)."""
        import pandas as pd

        return pd.DataFrame(self.episodes)

    def save(self, dir):
        """Writes ``episodes.csv`` and ``weights.safetensors`` into ``dir`` as ``facl run`` does."""
        self._native.save(str(dir))


class RunResult(Trials):
    """What ``run`` trained, and ``info``: backend, wall seconds, agent-steps, ``dir`` (where
    kept) and ``run`` (its ``run.json``)."""

    def __init__(self, native, info):
        super().__init__(native)
        self.info = _info(info)


class ExperimentResult:
    """What ``experiment`` trained: ``conditions`` (``{"source", "frt", "scratch", controls…:
    Trials}``), ``metrics`` (its ``metrics.json``), ``report`` (``report.md``) and ``info``."""

    def __init__(self, conditions, info):
        self.conditions = {name: Trials(native) for name, native in conditions}
        self.metrics = json.loads(info.pop("metrics_json") or "null")
        self.report = info.pop("report_md")
        self.info = _info(info)


class SweepResult:
    """What ``sweep`` ran: ``points`` (``sweep.csv`` as ``{column: array}``), ``episodes``
    (``episodes.csv`` likewise), ``report`` (``report.md``) and ``info``."""

    def __init__(self, info):
        self.points = _columns(info.pop("sweep_csv"))
        self.episodes = _columns(info.pop("episodes_csv"))
        self.report = info.pop("report_md")
        self.info = _info(info)

    def dataframe(self):
        import pandas as pd

        return pd.DataFrame(self.points)


def _info(info):
    text = info.pop("run_json")
    info["run"] = json.loads(text) if text else None
    return info


def _columns(text):
    """A CSV file's text as ``{column: array}``: numbers as float64 where every value is one."""
    if not text:
        return {}
    import csv
    import io

    rows = list(csv.reader(io.StringIO(text)))
    header, body = rows[0], rows[1:]
    columns = {}
    for i, name in enumerate(header):
        values = [row[i] for row in body]
        try:
            columns[name] = np.array([float(v) if v != "" else np.nan for v in values])
        except ValueError:
            columns[name] = np.array(values)
    return columns


def _call(config, set, trials, episodes, seed, out, force, resume, backend, progress):
    """The flags every study takes, as the native module reads them."""
    return {
        "config": str(config), "set": list(set), "trials": trials, "episodes": episodes,
        "seed": seed, "out": None if out is None else str(out), "force": force,
        "resume": resume, "backend": backend, "progress": progress,
    }


def run(config, *, set=(), trials=None, episodes=None, seed=None, init=None, out=None,
        force=False, resume=False, backend="auto", progress=None):
    """``facl run CONFIG``: trains a task file (or a built-in task, ``bundled_tasks()``).

    ``set`` takes ``--set``'s ``KEY=VALUE`` strings; ``out`` keeps the run's directory (a
    temporary one otherwise); ``progress(done, total)`` hears the episodes finished. Ctrl-C
    stops the run at its episodes' ends and raises ``KeyboardInterrupt``.
    """
    call = _call(config, set, trials, episodes, seed, out, force, resume, backend, progress)
    native, info = _facl.run(call, None if init is None else str(init))
    return RunResult(native, info)


def experiment(config, *, set=(), trials=None, episodes=None, seed=None, out=None,
               force=False, resume=False, backend="auto", progress=None):
    """``facl experiment CONFIG``: source, FRT and both target conditions (and controls)."""
    call = _call(config, set, trials, episodes, seed, out, force, resume, backend, progress)
    return ExperimentResult(*_facl.experiment(call))


def sweep(config, *, set=(), trials=None, episodes=None, seed=None, out=None, force=False,
          resume=False, backend="auto", progress=None):
    """``facl sweep CONFIG``: every grid point's trials, their statistics and the best point."""
    call = _call(config, set, trials, episodes, seed, out, force, resume, backend, progress)
    return SweepResult(_facl.sweep(call))


def transfer(source, target, out, *, options=None, force=False):
    """``facl transfer``: FRT of the weights ``source`` onto the task file ``target``, written to
    ``out`` (for ``run(init=out)``); returns each target learner's mapping in words, as
    ``facl transfer`` prints it."""
    return _facl.transfer(str(source), str(target), str(out),
                          options=None if options is None else str(options), force=force)


class Controller:
    """One learner's learned actor and critic from a ``weights.safetensors``: ``trial`` is an
    index or ``"mean"``. ``evaluate(states)`` over ``[N, inputs]`` gives u and V as ``facl fis``
    does (and with ``fired=True`` the fired rules and their strengths)."""

    def __init__(self, weights, agent, trial=0):
        self._native = _facl.Controller(str(weights), agent, str(trial))

    agent = property(lambda self: self._native.agent)
    inputs = property(lambda self: self._native.inputs)
    ranges = property(lambda self: self._native.ranges)
    rules = property(lambda self: self._native.rules)
    provenance = property(lambda self: self._native.provenance)

    def evaluate(self, states, fired=False):
        states = np.ascontiguousarray(np.atleast_2d(np.asarray(states, dtype=np.float32)))
        u, v, rules = self._native.evaluate(states, fired)
        if fired:
            return u, v, rules[0], rules[1]
        return u, v
