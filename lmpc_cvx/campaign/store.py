"""The campaign directory: one file per finished run, the table rebuilt from them.

::

    DIR/campaign.json          the normalized spec, its digest and the number of runs
    DIR/runs/<run_key>.json    one finished run (metrics, fallbacks, checks, step times), atomic
    DIR/trajectories/<key>.json the run's full trajectory (when the spec keeps them)
    DIR/table.parquet          the summary table (table.csv when pyarrow is not installed)
    DIR/.lock                  held by the campaign running in it (its name, process and host)

A run file is written atomically when the run finishes, so an interrupted campaign leaves only
complete files; a file that does not parse, has another schema or does not name its own run is
treated as missing and the run is computed again. The table is always rebuilt from the run
files, never appended to. One campaign runs in a directory at a time: :meth:`CampaignStore.lock`
holds ``.lock`` (an advisory ``flock``, released by the system when the process ends, killed or
not; where ``fcntl`` is missing, Windows, there is no lock).
"""

from __future__ import annotations

import contextlib
import math
import os
import socket
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from ..codec import decode_float
from ..errors import InvalidArgumentError, ResultFileError
from ..io import check_output_dir, read_json, write_atomic, write_json_atomic
from ..sim.result import RESULT_SCHEMA
from .run import METRICS, RUN_SCHEMA

CAMPAIGN_SCHEMA = "lmpc-cvx/campaign/1"
#: the columns of the table, before the parameter columns and after them
ID_COLUMNS = ("run_key", "scenario", "controller", "backend", "label", "sample")
#: the metrics that cannot be negative (MSEs, counts, times): a file with one below zero is invalid
NONNEGATIVE_METRICS = tuple(m for m in METRICS if m not in ("max_box_excess", "max_contraction_margin"))
OUTCOME_COLUMNS = ("status", "error", *METRICS, "wall_s")


class CampaignStore:
    """A campaign's directory.

    Parameters
    ----------
    root : str or Path
        The directory (created if missing).
    writable : bool
        Check that files can be written there (``False`` for a store that only reads: status,
        report, the table).

    Attributes
    ----------
    root : Path
        The directory.
    """

    def __init__(self, root: str | os.PathLike[str], *, writable: bool = True) -> None:
        # a store that only reads (status, report) needs no writable directory
        self.root = check_output_dir(root) if writable else Path(os.path.realpath(os.fspath(root)))
        self.runs_dir = self.root / "runs"
        self.trajectories_dir = self.root / "trajectories"

    # --- the spec -----------------------------------------------------------------------------
    def bind(self, spec: Any, n_runs: int) -> None:
        """Write ``campaign.json``, or check that the directory holds this same campaign.

        Parameters
        ----------
        spec : CampaignSpec
            The campaign.
        n_runs : int
            Its number of runs.

        Raises
        ------
        InvalidArgumentError
            If the directory holds runs of another campaign (another spec digest).
        """
        path = self.root / "campaign.json"
        info = {"schema": CAMPAIGN_SCHEMA, "name": spec.name, "digest": spec.digest, "runs": n_runs, "spec": spec.raw}
        if path.exists():
            try:
                old = read_json(path)
            except ResultFileError:
                old = None
            has_runs = self.runs_dir.is_dir() and any(self.runs_dir.glob("*.json"))
            if not isinstance(old, dict) and has_runs:
                raise InvalidArgumentError(
                    f"{path} is corrupt and {self.runs_dir} holds runs: cannot tell which campaign they belong to"
                )
            if isinstance(old, dict) and old.get("digest") not in (None, spec.digest):
                raise InvalidArgumentError(
                    f"{self.root} holds the runs of another campaign ({old.get('name')!r}, digest "
                    f"{str(old.get('digest'))[:12]}); use another --out directory"
                )
        self.runs_dir.mkdir(parents=True, exist_ok=True)
        write_json_atomic(path, info)

    @contextlib.contextmanager
    def lock(self, name: str) -> Iterator[None]:
        """Hold the directory for the campaign ``name``: a second run in it, of any spec, fails at once.

        Parameters
        ----------
        name : str
            The campaign's name, written into the lock for the message of the one that waits.

        Raises
        ------
        InvalidArgumentError
            If another process holds the directory (the message names its campaign, process
            and host).
        """
        try:
            import fcntl
        except ImportError:  # no advisory locks on this platform
            yield
            return
        self.root.mkdir(parents=True, exist_ok=True)
        with open(self.root / ".lock", "a+", encoding="utf-8") as fh:
            try:
                fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                fh.seek(0)
                holder = fh.read().strip() or "another process"
                raise InvalidArgumentError(
                    f"{self.root} is in use by {holder}; wait for it to end or use another --out directory"
                ) from None
            fh.seek(0)
            fh.truncate()
            fh.write(f"campaign {name!r} (process {os.getpid()} on {socket.gethostname()})\n")
            fh.flush()
            yield  # the lock goes with the file's closing (or the process's end)

    def info(self) -> dict[str, Any]:
        """The content of ``campaign.json``.

        Returns
        -------
        dict
            Schema, name, digest, number of runs and the spec.

        Raises
        ------
        InvalidArgumentError
            If the directory is not a campaign directory.
        """
        path = self.root / "campaign.json"
        try:
            info = read_json(path)
        except ResultFileError as exc:
            raise InvalidArgumentError(f"{self.root} is not a campaign directory: {exc}") from None
        if (
            not isinstance(info, dict)
            or info.get("schema") != CAMPAIGN_SCHEMA
            or not isinstance(info.get("spec"), dict)
        ):
            raise InvalidArgumentError(f"{path} is not a campaign file of schema {CAMPAIGN_SCHEMA} (with its spec)")
        return info

    # --- runs ----------------------------------------------------------------------------------
    def path(self, key: str) -> Path:
        """The file of run ``key``.

        Parameters
        ----------
        key : str
            The run key.

        Returns
        -------
        Path
            ``DIR/runs/<key>.json``.
        """
        return self.runs_dir / f"{key}.json"

    def load(self, key: str, run: Any = None) -> dict[str, Any] | None:
        """The record of a finished run, or ``None`` when it is missing, partial, corrupt or not that run.

        The one check of a run file, for ``run`` (what is finished), ``status`` and ``report``
        alike: the schema, the key, the status, every metric a number (a count, a time and an
        MSE never negative) and, given the run, the run it records and, for a run that keeps
        its trajectory, a readable trajectory file.

        Parameters
        ----------
        key : str
            The run key.
        run : RunSpec, optional
            The run: a file that records another identity (another spec wrote it, or it was
            edited) is not this run's, nor is a successful run that keeps its trajectory
            (``save_trajectory``) without a trajectory file of :data:`~lmpc_cvx.sim.result.RESULT_SCHEMA`.

        Returns
        -------
        dict or None
            The record with its metrics decoded.
        """
        try:
            data = read_json(self.path(key))
        except ResultFileError:
            return None
        if not isinstance(data, dict) or data.get("schema") != RUN_SCHEMA or data.get("run_key") != key:
            return None
        if data.get("status") not in ("ok", "failed") or not isinstance(data.get("metrics"), dict):
            return None
        try:
            data["metrics"] = {m: _number(data["metrics"][m]) for m in METRICS}
            data["wall_s"] = _number(data.get("wall_s", math.nan))
        except (KeyError, ResultFileError, TypeError):
            return None
        if not isinstance(data.get("identity"), dict) or not isinstance(data.get("params"), dict):
            return None
        if any(data["metrics"][m] < 0 for m in NONNEGATIVE_METRICS):  # NaN (a failed run's) passes
            return None
        if run is not None and _plain(data["identity"]) != _plain(run.identity):
            return None
        if run is not None and run.save_trajectory and data["status"] == "ok" and not self._trajectory(key):
            return None
        return data

    def _trajectory(self, key: str) -> bool:
        """Whether run ``key``'s trajectory file is there and is a simulation result (its schema read)."""
        try:
            data = read_json(self.trajectories_dir / f"{key}.json")
        except ResultFileError:
            return False
        return isinstance(data, dict) and data.get("schema") == RESULT_SCHEMA

    def finished(self, runs: list[Any], *, retry_failed: bool = False) -> set[str]:
        """The keys of ``runs`` whose run file is complete and is that run (failed runs too unless ``retry_failed``).

        A file whose recorded identity differs from the run's (another spec wrote it) is not
        finished: the run is computed again.

        Parameters
        ----------
        runs : list of RunSpec
            The campaign's runs.
        retry_failed : bool
            Count failed runs as not finished (to compute them again).

        Returns
        -------
        set of str
            The finished keys.
        """
        present = {p.stem for p in self.runs_dir.glob("*.json")} if self.runs_dir.is_dir() else set()
        done = set()
        for run in runs:
            if run.key in present:
                record = self.load(run.key, run)
                if record is None:
                    continue
                if not (retry_failed and record["status"] == "failed"):
                    done.add(run.key)
        return done

    def save(self, record: dict[str, Any]) -> Path:
        """Write a finished run atomically (its trajectory, if any, to ``trajectories/``).

        Parameters
        ----------
        record : dict
            The record of :func:`~lmpc_cvx.campaign.run.execute`.

        Returns
        -------
        Path
            The run file.
        """
        record = dict(record)
        trajectory = record.pop("trajectory", None)
        if trajectory is not None:
            self.trajectories_dir.mkdir(exist_ok=True)
            write_json_atomic(self.trajectories_dir / f"{record['run_key']}.json", trajectory)
        return write_json_atomic(self.path(record["run_key"]), record)

    # --- the table -----------------------------------------------------------------------------
    def table(
        self,
        keys: list[str] | None = None,
        parameters: list[str] | None = None,
        runs: dict[str, Any] | None = None,
    ) -> Any:
        """The summary table rebuilt from the run files: one row per finished run.

        Parameters
        ----------
        keys : list of str, optional
            The runs to include, in this order (default: every run file, sorted by key).
        parameters : list of str, optional
            Parameter columns to have even when no finished run has them (the spec's grid and
            random parameters); a run that does not take a parameter has NaN there.
        runs : dict of str to RunSpec, optional
            The runs by key: a file that is not its run's is left out (as :meth:`load` leaves it).

        Returns
        -------
        pandas.DataFrame
            Columns :data:`ID_COLUMNS`, the grid and random parameters by their spec names,
            then :data:`OUTCOME_COLUMNS`.
        """
        import pandas as pd

        if keys is None:
            keys = sorted(p.stem for p in self.runs_dir.glob("*.json")) if self.runs_dir.is_dir() else []
        rows, params = [], list(parameters or [])
        for key in keys:
            record = self.load(key, None if runs is None else runs.get(key))
            if record is None:
                continue
            ident = record["identity"]
            row: dict[str, Any] = {
                "run_key": key,
                "scenario": ident.get("scenario"),
                "controller": ident.get("controller"),
                "backend": ident.get("backend"),
                "label": ident.get("label"),
                "sample": ident.get("sample"),
            }
            for name, value in record["params"].items():
                if name not in params:
                    params.append(name)
                row[name] = value
            row["status"], row["error"] = record["status"], record.get("error")
            row.update(record["metrics"])
            row["wall_s"] = record["wall_s"]
            rows.append(row)
        columns = [*ID_COLUMNS, *params, *OUTCOME_COLUMNS]
        return pd.DataFrame(rows, columns=columns)

    def write_table(self, table: Any) -> Path:
        """Write the table as Parquet (``table.parquet``), or CSV when pyarrow is missing.

        Parameters
        ----------
        table : pandas.DataFrame
            The table of :meth:`table`.

        Returns
        -------
        Path
            The file written.
        """
        try:
            import pyarrow  # noqa: F401
        except ImportError:
            return write_atomic(self.root / "table.csv", table.to_csv(index=False))
        import io

        buffer = io.BytesIO()
        table.to_parquet(buffer, index=False)
        return write_atomic(self.root / "table.parquet", buffer.getvalue())


def _plain(obj: Any) -> Any:
    """``obj`` as it reads back from JSON (tuples become lists), for comparisons."""
    import json

    return json.loads(json.dumps(obj, default=str))


def _number(value: Any) -> float | int:
    """A metric as stored: an int (counts), a float, or a non-finite float written as a string."""
    if isinstance(value, bool):
        raise TypeError("a metric is a number, not a boolean")
    if isinstance(value, (int, float)):
        return value
    return decode_float(value, "metrics")
