"""uh1h-fit from Python: system identification of the NASA TM-73254 UH-1H model.

The same verbs as the command line, on the same library (each call runs the
library's code; nothing here re-implements it)::

    import uh1h_fit
    rec = uh1h_fit.read("flightdata/sample-flight.mcap")
    rec.channels            # a pyarrow.Table: time_s, then every channel
    rec.maneuvers           # [{"name": ..., "condition": "hover", ...}, ...]
    fit = uh1h_fit.fit("flightdata/sample-flight.mcap", write=False)
    fit.coefficients["main_rotor.constants.R6"]["estimate"]
    fit.residuals           # a pyarrow.Table per maneuver and sample

Long calls release the GIL and stop at their next safe point on Ctrl-C
(KeyboardInterrupt), leaving nothing half-written.  Errors are
:class:`Error` (or one of its kinds) with the CLI's one-line cause; a bad
argument is a :class:`ValueError`.
"""

from __future__ import annotations

import json
import os
import warnings as _warnings
from typing import Any, Dict, List, Optional, Sequence, Union

import pyarrow as _pa

from . import _native
from ._native import CoefficientError, Error, FitError, RecordError, SpecError, WriteError

__version__ = _native.__version__
__all__ = [
    "read",
    "fit",
    "simulate",
    "freq",
    "validate",
    "Record",
    "FitResult",
    "FreqResult",
    "ValidationResult",
    "Error",
    "RecordError",
    "CoefficientError",
    "SpecError",
    "FitError",
    "WriteError",
    "Uh1hFitWarning",
]

PathLike = Union[str, "os.PathLike[str]"]


class Uh1hFitWarning(UserWarning):
    """What a verb warns of along the way (a guessed maneuver, a gap in a channel)."""


def _path(p: Optional[PathLike]) -> Optional[str]:
    return None if p is None else os.fspath(p)


def _said(heard: Sequence[tuple]) -> List[str]:
    """The warnings a verb said, each also issued as a Python warning."""
    out = []
    for kind, text in heard:
        if kind == "warning":
            _warnings.warn(text, Uh1hFitWarning, stacklevel=3)
            out.append(text)
    return out


class Record:
    """A flight record on one time base.

    Attributes:
        source: the file it was read from.
        channels: a ``pyarrow.Table``: ``time_s``, then every channel the
            record holds, in the units its name carries (``q_rad_s``,
            ``airspeed_m_s``, controls in inches); NaN where a channel has no
            data.  ``polars.from_arrow(rec.channels)`` takes it without a copy.
        maneuvers: the maneuvers found in it, a dict each as ``uh1h-fit
            inspect --json`` gives them: ``name``, ``condition``, ``axis``,
            ``shape``, ``start_s``, ``end_s``, ``amplitude_in``, ``hold_s``,
            ``airspeed_kt``, ``trim_start_s``, ``trim_end_s``, ``run``,
            ``marked``.
        warnings: what the reader and the maneuver detection warned of.
        metadata: the record's metadata (aircraft, loading, ...), as text.
    """

    def __init__(self, source: str, stream: Any, maneuvers: str, heard: Sequence[tuple], metadata: str):
        self.source = source
        self.channels: _pa.Table = _pa.table(stream)
        self.maneuvers: List[Dict[str, Any]] = json.loads(maneuvers)
        self.warnings: List[str] = _said(heard)
        self.metadata: Dict[str, str] = json.loads(metadata)

    def __repr__(self) -> str:
        n = self.channels.num_rows
        span = self.channels.column("time_s")[n - 1].as_py() if n else 0.0
        return (
            f"<Record {self.source!r}: {self.channels.num_columns - 1} channels, {n} samples "
            f"({span:.1f} s), {len(self.maneuvers)} maneuvers>"
        )


class FitResult:
    """A finished fit.

    Attributes:
        coefficients: dict keyed by coefficient name, each with the fields of
            the CLI's ``--json`` coefficients (``start``, ``estimate``,
            ``std_error``, ``ci95``, ``insensitivity_percent``, ...).
        residuals: for a time-domain fit a ``pyarrow.Table`` of every fitted
            maneuver's samples: ``maneuver``, ``time_s``, and per output
            ``<channel>``, ``<channel>_model``, ``<channel>_residual`` in the
            record's units; None for a frequency-domain fit.
        converged: whether the fit converged.
        fitted_set, report, recording: the files written (None where not).
        warnings: what the fit warned of.
    """

    def __init__(self, summary: str, residuals: Any, heard: Sequence[tuple]):
        self._summary: Dict[str, Any] = json.loads(summary)
        self.coefficients: Dict[str, Dict[str, Any]] = self._summary.get("coefficients", {})
        self.residuals: Optional[_pa.Table] = None if residuals is None else _pa.table(residuals)
        self.warnings: List[str] = _said(heard)

    @property
    def converged(self) -> bool:
        return bool(self._summary.get("converged", False))

    @property
    def fitted_set(self) -> Optional[str]:
        return self._summary.get("fitted_set")

    @property
    def report(self) -> Optional[str]:
        return self._summary.get("report")

    @property
    def recording(self) -> Optional[str]:
        return self._summary.get("recording")

    def to_dict(self) -> Dict[str, Any]:
        """The CLI's ``fit --json`` object."""
        return json.loads(json.dumps(self._summary))

    def __repr__(self) -> str:
        state = "converged" if self.converged else "not converged"
        return f"<FitResult {len(self.coefficients)} coefficients, {state}>"


class FreqResult:
    """The frequency responses of a record's sweeps against the model.

    Attributes:
        responses: the CLI's ``freq --json`` responses, a dict each.
        report: the report written (None with ``report=False``).
        warnings: what the analysis warned of.
    """

    def __init__(self, summary: str, report: Optional[str], heard: Sequence[tuple]):
        self._summary: Dict[str, Any] = json.loads(summary)
        self.responses: List[Dict[str, Any]] = self._summary.get("responses", [])
        self.report = report
        self.warnings: List[str] = _said(heard)

    def to_dict(self) -> Dict[str, Any]:
        """The CLI's ``freq --json`` object."""
        return json.loads(json.dumps(self._summary))

    def __repr__(self) -> str:
        return f"<FreqResult {len(self.responses)} responses>"


class ValidationResult:
    """A coefficient set flown against a record it was not fitted to.

    Attributes:
        maneuvers: each maneuver's figures and verdict (the CLI's ``--json``).
        passed: every maneuver passed.
        report, recording: the files written.
        warnings: what the validation warned of.
    """

    def __init__(self, summary: str, heard: Sequence[tuple]):
        self._summary: Dict[str, Any] = json.loads(summary)
        self.maneuvers: List[Dict[str, Any]] = self._summary.get("maneuvers", [])
        self.warnings: List[str] = _said(heard)

    @property
    def passed(self) -> bool:
        return bool(self._summary.get("summary", {}).get("all_pass", False))

    @property
    def report(self) -> Optional[str]:
        return self._summary.get("report")

    @property
    def recording(self) -> Optional[str]:
        return self._summary.get("recording")

    def to_dict(self) -> Dict[str, Any]:
        """The CLI's ``validate --json`` object."""
        return json.loads(json.dumps(self._summary))

    def __repr__(self) -> str:
        n = sum(1 for m in self.maneuvers if m.get("pass", False))
        return f"<ValidationResult {n} of {len(self.maneuvers)} maneuvers pass>"


def read(path: PathLike, map: Optional[PathLike] = None, rate_hz: float = 100.0, salvage: bool = False) -> Record:
    """Read a flight record (MCAP, CSV; a ROS 2 bag through a channel ``map``)
    onto one time base at ``rate_hz``, and find its maneuvers.
    ``salvage`` reads a truncated MCAP up to the cut."""
    return Record(*_native.read(_path(path), map=_path(map), rate_hz=rate_hz, salvage=salvage))


def fit(
    path: PathLike,
    spec: Optional[PathLike] = None,
    coeffs: Optional[PathLike] = None,
    name: Optional[str] = None,
    method: Optional[str] = None,
    domain: Optional[str] = None,
    *,
    write: bool = True,
    map: Optional[PathLike] = None,
    rate_hz: float = 100.0,
    fits_dir: PathLike = "fits",
    reports_dir: PathLike = "reports",
    run: Optional[str] = None,
    recording: bool = True,
    force: bool = False,
    no_compat: bool = False,
    structure: Optional[Union[str, Sequence[str]]] = None,
    sweeps: Optional[PathLike] = None,
    holdout: Optional[str] = None,
    find_schedule: bool = False,
    find_structure: bool = False,
    weight_lb: Optional[float] = None,
    cg_station_in: Optional[float] = None,
    model: Optional[PathLike] = None,
) -> FitResult:
    """Fit the model's coefficients to every maneuver of a flight record at
    once, as ``uh1h-fit fit`` does: the same arguments (``method``:
    ``"input-noise"``, ``"output-error"`` or ``"filter-error"``; ``domain``:
    ``"time"``, ``"frequency"`` or ``"both"``; each defaults to the spec's,
    else input-noise in the time domain), the same result (``to_dict()`` is the
    CLI's ``--json``), and the same files: ``fits/<name>.toml``,
    ``reports/<name>/`` (report and ``fit.rrd``), unless ``write=False``.
    With ``model`` (a model file: a derivative model or a transfer function,
    ``docs/models.md``), that model is fitted instead of the TM-73254 UH-1H,
    and its fitted model file written to ``fits/models/<name>.toml``."""
    if structure is not None and not isinstance(structure, str):
        structure = ",".join(structure)
    return FitResult(
        *_native.fit(
            _path(path),
            spec=_path(spec),
            coeffs=_path(coeffs),
            name=name,
            method=method,
            domain=domain,
            write=write,
            map=_path(map),
            rate_hz=rate_hz,
            fits_dir=_path(fits_dir),
            reports_dir=_path(reports_dir),
            run=run,
            recording=recording,
            force=force,
            no_compat=no_compat,
            structure=structure,
            sweeps=_path(sweeps),
            holdout=holdout,
            find_schedule=find_schedule,
            find_structure=find_structure,
            weight_lb=weight_lb,
            cg_station_in=cg_station_in,
            model=_path(model),
        )
    )


def simulate(
    condition: str = "hover",
    steps: Sequence[str] = (),
    coeffs: Optional[PathLike] = None,
    duration_s: float = 12.0,
    dt_s: float = 0.01,
    out: Optional[PathLike] = None,
    *,
    weight_lb: Optional[float] = None,
    cg_station_in: Optional[float] = None,
    density_altitude_ft: float = 0.0,
    climb_fpm: float = 0.0,
    sideslip_deg: float = 0.0,
    hub_height_ft: Optional[float] = None,
) -> Record:
    """Trim the model at ``condition`` (``"hover"``, ``"60kt"``) and fly
    control ``steps`` (``"long:1in@1s"``, at most one per control) from there,
    as ``uh1h-fit sim`` does; the time history is returned as a
    :class:`Record` (and written to ``out``, .csv or .mcap, if given)."""
    rec, trim = _native.simulate(
        condition=condition,
        steps=list(steps),
        coeffs=_path(coeffs),
        duration_s=duration_s,
        dt_s=dt_s,
        out=_path(out),
        weight_lb=weight_lb,
        cg_station_in=cg_station_in,
        density_altitude_ft=density_altitude_ft,
        climb_fpm=climb_fpm,
        sideslip_deg=sideslip_deg,
        hub_height_ft=hub_height_ft,
    )
    record = Record(*rec)
    record.metadata["trim"] = trim
    return record


def freq(
    path: PathLike,
    coeffs: Optional[PathLike] = None,
    *,
    map: Optional[PathLike] = None,
    rate_hz: float = 100.0,
    report: bool = True,
    reports_dir: PathLike = "reports",
    run: Optional[str] = None,
    weight_lb: Optional[float] = None,
    cg_station_in: Optional[float] = None,
) -> FreqResult:
    """The frequency responses of a record's sweeps against the model's
    (``coeffs``, default the report's baseline), as ``uh1h-fit freq`` does;
    the report goes to ``reports/<record>-freq/`` unless ``report=False``."""
    return FreqResult(
        *_native.freq(
            _path(path),
            coeffs=_path(coeffs),
            map=_path(map),
            rate_hz=rate_hz,
            report=report,
            reports_dir=_path(reports_dir),
            run=run,
            weight_lb=weight_lb,
            cg_station_in=cg_station_in,
        )
    )


def validate(
    path: PathLike,
    coeffs: Optional[PathLike] = None,
    spec: Optional[PathLike] = None,
    *,
    map: Optional[PathLike] = None,
    rate_hz: float = 100.0,
    reports_dir: PathLike = "reports",
    run: Optional[str] = None,
    recording: bool = True,
    no_compat: bool = False,
    weight_lb: Optional[float] = None,
    cg_station_in: Optional[float] = None,
    model: Optional[PathLike] = None,
) -> ValidationResult:
    """Fly the set ``coeffs`` against a record it was not fitted to, as
    ``uh1h-fit validate`` does, and judge every maneuver; the report goes to
    ``reports/<record>-validate-<set>/``.  With ``model`` instead of
    ``coeffs``, a model file (a fitted one at its estimates) is flown."""
    return ValidationResult(
        *_native.validate(
            _path(path),
            _path(coeffs),
            spec=_path(spec),
            map=_path(map),
            rate_hz=rate_hz,
            reports_dir=_path(reports_dir),
            run=run,
            recording=recording,
            no_compat=no_compat,
            weight_lb=weight_lb,
            cg_station_in=cg_station_in,
            model=_path(model),
        )
    )
