"""The result of a closed-loop run and its JSON form, schema ``lmpc-cvx/simulation-result/3``.

:class:`SimulationResult` holds the run's arrays and the controller's records; its JSON
form reads back exactly (:meth:`SimulationResult.from_dict`), and the documents of the
previous schemas :data:`RESULT_SCHEMA_V2` and :data:`RESULT_SCHEMA_V1` are read too. The
tracking error is measured as docs/protocol.md defines it (:func:`tracking_mse`).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._validation import FloatArray
from ..control.base import STATUS_FALLBACK, StepRecord
from ..errors import ResultFileError
from ..io import (
    decode_array,
    decode_float,
    decode_value,
    encode_array,
    encode_float,
    encode_value,
    read_json,
    write_json_atomic,
)
from ..model import INTEGRATORS, NU, NX, wrap_angle

#: version of the JSON layout written by :meth:`SimulationResult.to_json`
RESULT_SCHEMA = "lmpc-cvx/simulation-result/3"
#: the previous schema (no ``n_thrusters``; the thrust width is read from the rows), still read
RESULT_SCHEMA_V2 = "lmpc-cvx/simulation-result/2"
#: the previous layout, still read: non-finite floats were written as ``null``
RESULT_SCHEMA_V1 = "lmpc-cvx/simulation-result/1"


def tracking_mse(t: FloatArray, x: FloatArray, reference: FloatArray) -> dict[str, float]:
    """MSE per axis of ``eta - eta_d`` over the rows given, heading error wrapped.

    Parameters
    ----------
    t : ndarray
        Sample times, shape ``(K,)`` (not used in the mean; kept for the call's symmetry).
    x : ndarray
        States, shape ``(K, 6)``.
    reference : ndarray
        ``[x_d, y_d, psi_d]``, shape ``(K, 3)``.

    Returns
    -------
    dict of str to float
        ``{"x", "y", "psi"}``; NaN for ``K = 0``.
    """
    err = x[:, :3] - reference[:, :3]
    err[:, 2] = wrap_angle(err[:, 2])
    mse = np.mean(err**2, axis=0) if len(err) else np.full(3, np.nan)
    return {"x": float(mse[0]), "y": float(mse[1]), "psi": float(mse[2])}


@dataclass
class SimulationResult:
    """A closed-loop run.

    Attributes
    ----------
    scenario : str or None
        The scenario's name, if the run is one.
    controller : str
        The controller's name.
    backend : str or None
        The controller's QP or NLP backend.
    dt : float
        Sampling period [s].
    integrator : str
        The plant's integrator.
    t : ndarray
        Sample times, shape ``(steps + 1,)``.
    x : ndarray
        States at those times, shape ``(steps + 1, 6)``.
    thrust : ndarray
        Applied thrusts, shape ``(steps, 4)``; row ``k`` is held over ``[t_k, t_k+1)``.
    reference : ndarray
        ``[x_d, y_d, psi_d]`` at each time, shape ``(steps + 1, 3)``. In the partial result
        of a run stopped because the trajectory could not be evaluated at ``t_steps``,
        the last row is NaN.
    records : list of StepRecord
        The controller's record of each step.
    mse : dict of str to float
        ``{"x", "y", "psi"}``: tracking MSE over steps ``0 .. steps-1`` (docs/protocol.md).
    max_abs_thrust : float
        Largest ``|thrust_i|`` applied.
    meta : dict
        Free-form data of the caller's (JSON-serializable).
    """

    scenario: str | None
    controller: str
    backend: str | None
    dt: float
    integrator: str
    t: FloatArray
    x: FloatArray
    thrust: FloatArray
    reference: FloatArray
    records: list[StepRecord]
    mse: dict[str, float]
    max_abs_thrust: float
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def steps(self) -> int:
        """Number of control steps taken."""
        return len(self.thrust)

    @property
    def fallbacks(self) -> dict[str, int]:
        """Number of fallback steps by reason."""
        out: dict[str, int] = {}
        for r in self.records:
            if r.status == STATUS_FALLBACK:
                key = r.fallback_reason or "unknown"
                out[key] = out.get(key, 0) + 1
        return out

    def step_times(self) -> FloatArray:
        """Controller wall time of each step [s]."""
        return np.array([r.time_s for r in self.records])

    # --- JSON ---------------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """The JSON object of schema :data:`RESULT_SCHEMA` (``lmpc-cvx/simulation-result/3``).

        Keys: ``schema``, ``scenario``, ``controller``, ``backend`` (strings or ``null``),
        ``dt``, ``integrator``, ``n_thrusters`` (the thrust columns, also for a run of no
        step), the arrays ``t``, ``x``, ``thrust``, ``reference`` (lists, of
        rows for the matrices), ``mse`` (``x``, ``y``, ``psi``), ``max_abs_thrust``,
        ``fallbacks`` (count by reason, derived from the records and not read back),
        ``steps`` (one :meth:`StepRecord.to_dict` object per step) and ``meta``.

        Every float that the schema expects is a JSON number when finite and one of the
        strings ``"NaN"``, ``"Infinity"``, ``"-Infinity"`` otherwise; in the free-form
        dictionaries ``meta`` and a step's ``info`` a non-finite float is
        ``{"$float": "NaN"}`` (``"Infinity"``, ``"-Infinity"``), so that a string stays a
        string (see :mod:`lmpc_cvx.io`). The round trip through :meth:`from_dict` is exact.

        Returns
        -------
        dict
            JSON-ready data; :func:`json.dumps` with ``allow_nan=False`` accepts it.
        """
        return {
            "schema": RESULT_SCHEMA,
            "scenario": self.scenario,
            "controller": self.controller,
            "backend": self.backend,
            "dt": encode_float(self.dt),
            "integrator": self.integrator,
            "n_thrusters": int(self.thrust.shape[1]) if self.thrust.ndim == 2 else NU,
            "t": encode_array(self.t),
            "x": encode_array(self.x),
            "thrust": encode_array(self.thrust),
            "reference": encode_array(self.reference),
            "mse": {str(k): encode_float(v) for k, v in self.mse.items()},
            "max_abs_thrust": encode_float(self.max_abs_thrust),
            "fallbacks": self.fallbacks,
            "steps": [r.to_dict() for r in self.records],
            "meta": encode_value(dict(self.meta)),
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> SimulationResult:
        """Inverse of :meth:`to_dict`; every key is checked.

        Documents of the previous schemas are read too: ``lmpc-cvx/simulation-result/2`` (the
        thrust width is that of the rows, 4 for a run of no step) and ``/1`` (its ``null``
        where a float is expected is read as NaN).

        Parameters
        ----------
        data : dict
            The JSON object.

        Returns
        -------
        SimulationResult
            The run.

        Raises
        ------
        lmpc_cvx.errors.ResultFileError
            If ``data`` is not a simulation result of a known schema, misses a key, has an
            unknown key, a value of the wrong type or arrays of inconsistent lengths; the
            message names the key (``steps[3].solver.objective``).
        """
        schema = _schema(data)
        read = _Reader(data, legacy=schema == RESULT_SCHEMA_V1)
        t, x, thrust, reference = read.arrays(schema)
        records = read.records()
        _check_lengths(t, x, thrust, reference, records)
        mse = read.mse()
        meta = data.get("meta", {})
        if not isinstance(meta, dict):
            raise ResultFileError(f"expected an object, got {meta!r:.60}", "meta")
        dt = read.number(read.need("dt"), "dt")
        if not (math.isfinite(dt) and dt > 0.0):
            raise ResultFileError(f"expected a finite number > 0, got {dt!r}", "dt")
        integrator = read.text("integrator", False)
        if integrator not in INTEGRATORS:
            raise ResultFileError(f"expected one of {INTEGRATORS}, got {integrator!r}", "integrator")
        result = cls(
            scenario=read.text("scenario", True),
            controller=read.text("controller", False),
            backend=read.text("backend", True),
            dt=dt,
            integrator=integrator,
            t=t,
            x=x,
            thrust=thrust,
            reference=reference,
            records=records,
            mse={str(k): read.number(v, f"mse.{k}") for k, v in mse.items()},
            max_abs_thrust=read.number(read.need("max_abs_thrust"), "max_abs_thrust"),
            meta=decode_value(meta, "meta"),
        )
        # the fallback counts are derived from the records; a file whose counts disagree is corrupt
        if "fallbacks" in data and data["fallbacks"] != result.fallbacks:
            raise ResultFileError(
                f"does not match the step records: {data['fallbacks']!r:.80} recorded, {result.fallbacks!r} counted",
                "fallbacks",
            )
        return result

    def to_json(self, path: str | os.PathLike[str]) -> Path:
        """Write the result to ``path`` atomically (see :func:`lmpc_cvx.io.write_atomic`).

        Parameters
        ----------
        path : str or os.PathLike
            The file; a symbolic link is followed.

        Returns
        -------
        Path
            ``path``.

        Raises
        ------
        lmpc_cvx.errors.OutputFileError
            If the file cannot be written; a previous file is left intact.
        """
        return write_json_atomic(path, self.to_dict())

    @classmethod
    def from_json(cls, path: str | os.PathLike[str]) -> SimulationResult:
        """Load a result written by :meth:`to_json`.

        Parameters
        ----------
        path : str or os.PathLike
            The file.

        Returns
        -------
        SimulationResult
            The run, every float as it was written.

        Raises
        ------
        lmpc_cvx.errors.ResultFileError
            If the file cannot be read, is not JSON or not a valid simulation result; the
            message names the file and what is wrong.
        """
        data = read_json(path)
        try:
            return cls.from_dict(data)
        except ResultFileError as exc:
            raise exc.located(path=os.fspath(path)) from None


_RESULT_KEYS = {
    "schema",
    "n_thrusters",
    "scenario",
    "controller",
    "backend",
    "dt",
    "integrator",
    "t",
    "x",
    "thrust",
    "reference",
    "mse",
    "max_abs_thrust",
    "fallbacks",
    "steps",
    "meta",
}


def _thrust_width(rows: Any) -> int:
    """The number of thrust columns of a result file: the first row's length (4 when empty)."""
    if isinstance(rows, list) and rows and isinstance(rows[0], list) and len(rows[0]) >= 3:
        return len(rows[0])
    return NU


def _schema(data: Any) -> str:
    """The schema of a result document, checked (a known one, no unknown key)."""
    if not isinstance(data, dict):
        raise ResultFileError(f"expected a JSON object (a simulation result), got {type(data).__name__}")
    if "schema" not in data:
        raise ResultFileError(f"not a simulation result: no 'schema' key (expected {RESULT_SCHEMA!r})")
    schema = data["schema"]
    if schema not in (RESULT_SCHEMA, RESULT_SCHEMA_V2, RESULT_SCHEMA_V1):
        raise ResultFileError(
            f"unsupported schema {schema!r}: this version reads {RESULT_SCHEMA!r}, {RESULT_SCHEMA_V2!r} "
            f"and {RESULT_SCHEMA_V1!r}",
            "schema",
        )
    unknown = set(data) - _RESULT_KEYS
    if unknown:
        raise ResultFileError(f"unknown keys {sorted(unknown)}")
    return str(schema)


class _Reader:
    """The values of a result document, each read with an error that names its key.

    ``legacy``: a document of :data:`RESULT_SCHEMA_V1`, whose ``null`` where a float is
    expected is read as NaN.
    """

    def __init__(self, data: dict[str, Any], *, legacy: bool) -> None:
        self.data = data
        self.legacy = legacy

    def need(self, key: str) -> Any:
        if key not in self.data:
            raise ResultFileError("missing key", key)
        return self.data[key]

    def text(self, key: str, optional: bool) -> Any:
        value = self.need(key)
        if isinstance(value, str) or (optional and value is None):
            return value
        raise ResultFileError(f"expected a string{' or null' if optional else ''}, got {value!r:.60}", key)

    def number(self, value: Any, where: str) -> float:
        return decode_float(value, where, null_is_nan=self.legacy)

    def arrays(self, schema: str) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """``t``, ``x``, ``thrust`` (its width: ``n_thrusters``, or the rows' before schema 3) and ``reference``."""
        legacy = self.legacy
        t = decode_array(self.need("t"), "t", null_is_nan=legacy)
        x = decode_array(self.need("x"), "x", width=NX, null_is_nan=legacy)
        if schema == RESULT_SCHEMA:
            width = self.need("n_thrusters")
            if isinstance(width, bool) or not isinstance(width, int) or width < 3:
                raise ResultFileError(f"expected an integer >= 3, got {width!r:.60}", "n_thrusters")
        elif "n_thrusters" in self.data:
            raise ResultFileError(f"unknown keys ['n_thrusters'] in a {schema} document")
        else:
            width = _thrust_width(self.need("thrust"))
        thrust = decode_array(self.need("thrust"), "thrust", width=width, null_is_nan=legacy)
        reference = decode_array(self.need("reference"), "reference", width=3, null_is_nan=legacy)
        return t, x, thrust, reference

    def records(self) -> list[StepRecord]:
        """The step records of ``steps``; an error names the step (``steps[3].solver.objective``)."""
        steps = self.need("steps")
        if not isinstance(steps, list):
            raise ResultFileError(f"expected a list of step records, got {steps!r:.60}", "steps")
        records = []
        for i, item in enumerate(steps):
            try:
                records.append(StepRecord.from_dict(item, null_is_nan=self.legacy))
            except ResultFileError as exc:
                raise exc.located(f"steps[{i}]") from None
        return records

    def mse(self) -> dict[str, Any]:
        """The ``mse`` object, its keys checked (the values are read by :meth:`number`)."""
        mse = self.need("mse")
        if not isinstance(mse, dict):
            raise ResultFileError(f"expected an object, got {mse!r:.60}", "mse")
        for axis in ("x", "y", "psi"):
            if axis not in mse:
                raise ResultFileError("missing key", f"mse.{axis}")
        extra = sorted(set(mse) - {"x", "y", "psi"})
        if extra:
            raise ResultFileError(f"unknown keys {extra}", "mse")
        return mse


def _check_lengths(
    t: FloatArray, x: FloatArray, thrust: FloatArray, reference: FloatArray, records: list[StepRecord]
) -> None:
    """Every array has a row per time, one more than the thrusts, and a record per thrust."""
    n = len(thrust)
    for key, length in (("t", len(t)), ("x", len(x)), ("reference", len(reference)), ("steps", len(records) + 1)):
        if length != n + 1:
            what = f"{length - 1} records" if key == "steps" else f"{length} rows"
            raise ResultFileError(f"has {what} for {n} thrusts (expected {n if key == 'steps' else n + 1})", key)
