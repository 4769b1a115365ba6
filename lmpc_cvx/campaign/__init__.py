"""Campaigns: Monte Carlo robustness studies and parameter sweeps of closed-loop runs.

A campaign is a spec (:mod:`.spec`: scenarios, controllers, a grid of conditions, random
parameters and a sample count) expanded into runs, each identified by a stable key. Runs execute
in a local process pool by default, or on a Dask cluster (:mod:`.executors`); every finished run
is written at once to ``DIR/runs/<key>.json`` (:mod:`.store`), so a campaign that is interrupted
resumes where it stopped, and the summary table is rebuilt from those files::

    from lmpc_cvx.campaign import Campaign

    campaign = Campaign.from_file("demo.toml")      # or Campaign.builtin("robustness")
    campaign.run("out")                              # local processes, one per core
    campaign.run("out", scheduler="tcp://host:8786") # the same runs on a Dask cluster
    table = campaign.table("out")                    # pandas.DataFrame, one row per run

The random parameters of a sample are drawn from ``numpy.random.SeedSequence(seed,
spawn_key=hash(scenario, condition, sample))``: the same for every controller (a paired
comparison) and independent of the executor, the number of workers and the order of completion.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import InvalidArgumentError, LmpcError, UnknownNameError
from .builtin import BUILTIN, builtin_names
from .run import execute
from .spec import CampaignSpec, CampaignSpecError, RunSpec, load_spec, parse_spec
from .store import CampaignStore

__all__ = [
    "Campaign",
    "CampaignSpec",
    "CampaignSpecError",
    "RunSpec",
    "RunStats",
    "builtin_names",
    "execute",
    "load_spec",
    "parse_spec",
]


@dataclass
class RunStats:
    """What :meth:`Campaign.run` did.

    Attributes
    ----------
    total : int
        The campaign's runs.
    skipped : int
        Runs already finished in the directory (not computed again).
    computed : int
        Runs computed now.
    failed : int
        Runs that raised (recorded with their error), among all finished ones.
    wall_s : float
        Seconds spent.
    table : Path or None
        The table file written.
    """

    total: int
    skipped: int
    computed: int
    failed: int
    wall_s: float
    table: Path | None = None


class Campaign:
    """A campaign ready to run.

    Parameters
    ----------
    spec : CampaignSpec
        The validated spec (:func:`~lmpc_cvx.campaign.spec.parse_spec`).

    Attributes
    ----------
    spec : CampaignSpec
        The spec.
    """

    def __init__(self, spec: CampaignSpec) -> None:
        if not isinstance(spec, CampaignSpec):
            raise InvalidArgumentError(f"spec must be a CampaignSpec, got {type(spec).__name__}")
        self.spec = spec
        self._last_dir: Path | None = None

    def __repr__(self) -> str:
        return f"Campaign({self.spec.name!r}, runs={len(self.runs())})"

    @classmethod
    def from_file(cls, path: str | os.PathLike[str]) -> Campaign:
        """The campaign of a TOML or JSON spec file.

        Parameters
        ----------
        path : str or os.PathLike
            The spec file.

        Returns
        -------
        Campaign
            The campaign.
        """
        return cls(load_spec(path))

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Campaign:
        """The campaign of a spec given as a dict (the structure of the TOML file).

        Parameters
        ----------
        data : dict
            The spec.

        Returns
        -------
        Campaign
            The campaign.
        """
        return cls(parse_spec(data))

    @classmethod
    def builtin(cls, name: str) -> Campaign:
        """A built-in campaign (:func:`~lmpc_cvx.campaign.builtin.builtin_names`).

        Parameters
        ----------
        name : str
            Its name, e.g. ``"robustness"``.

        Returns
        -------
        Campaign
            The campaign.
        """
        if name not in BUILTIN:
            raise UnknownNameError(f"unknown built-in campaign {name!r}; known: {', '.join(builtin_names())}")
        return cls(parse_spec(BUILTIN[name](), source=f"built-in campaign {name!r}"))

    @classmethod
    def load(cls, spec: str | os.PathLike[str]) -> Campaign:
        """A spec file, or a built-in campaign's name when no such file exists.

        Parameters
        ----------
        spec : str or os.PathLike
            A path or a name.

        Returns
        -------
        Campaign
            The campaign.
        """
        if isinstance(spec, str) and spec in BUILTIN and not Path(spec).exists():
            return cls.builtin(spec)
        return cls.from_file(spec)

    def with_samples(self, samples: int) -> Campaign:
        """The same campaign with another Monte Carlo sample count.

        Parameters
        ----------
        samples : int
            Samples per condition, ``>= 1``.

        Returns
        -------
        Campaign
            The new campaign.
        """
        return Campaign(self.spec.with_samples(samples))

    def runs(self) -> list[RunSpec]:
        """Every run of the campaign, in a stable order.

        Returns
        -------
        list of RunSpec
            The runs.
        """
        return self.spec.runs()

    def run(
        self,
        out_dir: str | os.PathLike[str],
        executor: str = "local",
        *,
        workers: int | None = None,
        scheduler: Any = None,
        progress: bool = True,
        retry_failed: bool = False,
        on_record: Callable[[dict[str, Any]], None] | None = None,
    ) -> RunStats:
        """Compute the runs not yet finished in ``out_dir`` and rebuild the table.

        Parameters
        ----------
        out_dir : str or os.PathLike
            The campaign directory (created if missing; one campaign per directory).
        executor : str
            ``"local"`` (a process pool, one process per worker; ``workers = 1`` runs in this
            process) or ``"dask"`` (needs ``scheduler``). A ``scheduler`` implies ``"dask"``.
        workers : int, optional
            Local processes, or the workers of a Dask LocalCluster (default: the cores).
        scheduler : str or distributed.Client, optional
            ``"tcp://HOST:PORT"``, ``"local"`` (a new LocalCluster) or a Client.
        progress : bool
            Show a progress bar with the rate and the time left.
        retry_failed : bool
            Compute failed runs again (by default a recorded failure is a finished run).
        on_record : callable, optional
            Called with each run's record as it is written (for tests and monitoring).

        Returns
        -------
        RunStats
            Total, skipped, computed and failed runs, and the table file.

        Raises
        ------
        InvalidArgumentError
            For a directory that holds another campaign, a bad executor or worker count, or an
            unreachable scheduler, and for a directory another process is running a campaign in.
        """
        if scheduler is not None:
            executor = "dask"
        if executor not in ("local", "dask"):
            raise InvalidArgumentError(f"executor must be 'local' or 'dask', got {executor!r}")
        if executor == "dask" and scheduler is None:
            raise InvalidArgumentError("the dask executor needs a scheduler: 'tcp://HOST:PORT' or 'local'")
        if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
            raise InvalidArgumentError(f"workers must be an integer >= 1, got {workers!r}")
        tic = time.perf_counter()
        store = CampaignStore(out_dir)
        with store.lock(self.spec.name):
            return self._run_locked(store, tic, executor, workers, scheduler, progress, retry_failed, on_record)

    def _run_locked(
        self,
        store: CampaignStore,
        tic: float,
        executor: str,
        workers: int | None,
        scheduler: Any,
        progress: bool,
        retry_failed: bool,
        on_record: Callable[[dict[str, Any]], None] | None,
    ) -> RunStats:
        """:meth:`run` in a directory this process holds."""
        from .executors import default_workers, run_dask, run_local

        runs = self.runs()
        keys = [r.key for r in runs]
        store.bind(self.spec, len(runs))
        self._last_dir = store.root
        done = store.finished(runs, retry_failed=retry_failed)
        todo = [r for r in runs if r.key not in done]
        bar = _progress(len(todo), self.spec.name) if progress and todo else None
        computed = 0

        def on_done(record: dict[str, Any]) -> None:
            nonlocal computed
            store.save(record)
            computed += 1
            if on_record is not None:
                on_record(record)
            if bar is not None:
                bar.update(1)
                if record["status"] != "ok":
                    bar.set_postfix_str(f"failed: {record['run_key']}")

        try:
            if executor == "local":
                run_local(todo, workers or min(default_workers(), max(1, len(todo))), on_done)
            else:
                run_dask(todo, scheduler, workers, on_done)
        except (InvalidArgumentError, KeyboardInterrupt):
            raise
        except Exception as exc:  # a worker process died (out of memory, killed): the finished runs are kept
            raise LmpcError(
                f"the campaign stopped after {computed} new runs: {type(exc).__name__}: {exc}; "
                "rerun the same command to resume"
            ) from exc
        finally:
            if bar is not None:
                bar.close()
        table = store.table(keys, self.parameters, {r.key: r for r in runs})
        path = store.write_table(table)
        failed = int((table["status"] == "failed").sum()) if len(table) else 0
        return RunStats(len(runs), len(done), computed, failed, time.perf_counter() - tic, path)

    def table(self, out_dir: str | os.PathLike[str] | None = None) -> Any:
        """The summary table of the finished runs, rebuilt from the run files.

        Parameters
        ----------
        out_dir : str or os.PathLike, optional
            The campaign directory (default: the one of the last :meth:`run`).

        Returns
        -------
        pandas.DataFrame
            One row per finished run of this campaign.
        """
        root = out_dir if out_dir is not None else self._last_dir
        if root is None:
            raise InvalidArgumentError("table() needs the campaign directory (or call run() first)")
        runs = self.runs()
        return CampaignStore(root, writable=False).table(
            [r.key for r in runs], self.parameters, {r.key: r for r in runs}
        )

    @property
    def parameters(self) -> list[str]:
        """list of str: The grid and random parameters, the table's parameter columns."""
        return [*self.spec.grid, *self.spec.random]


def status(out_dir: str | os.PathLike[str]) -> dict[str, Any]:
    """How far the campaign in ``out_dir`` is: runs finished, failed and missing.

    Parameters
    ----------
    out_dir : str or os.PathLike
        A campaign directory.

    Returns
    -------
    dict
        ``name``, ``runs``, ``finished``, ``ok``, ``failed``, ``missing``.
    """
    store = CampaignStore(out_dir, writable=False)
    info = store.info()
    spec = parse_spec(info["spec"], source=str(Path(out_dir) / "campaign.json"))
    runs = spec.runs()
    keys = [r.key for r in runs]
    table = store.table(keys, [*spec.grid, *spec.random], {r.key: r for r in runs})
    failed = int((table["status"] == "failed").sum()) if len(table) else 0
    return {
        "name": info["name"],
        "runs": len(keys),
        "finished": len(table),
        "ok": len(table) - failed,
        "failed": failed,
        "missing": len(keys) - len(table),
    }


def _progress(total: int, name: str) -> Any:
    import sys

    from tqdm import tqdm

    # no bar where stderr is not a terminal (a log file, a pipe): tqdm's disable=None
    return tqdm(total=total, desc=f"campaign {name}", unit="run", file=sys.stderr, dynamic_ncols=True, disable=None)
