"""Type stubs of uh1h_fit (the docstrings are in __init__.py)."""

import os
from typing import Any, Dict, List, Optional, Sequence, Union

import pyarrow

PathLike = Union[str, os.PathLike[str]]

__version__: str

class Error(Exception): ...
class RecordError(Error): ...
class CoefficientError(Error): ...
class SpecError(Error): ...
class FitError(Error): ...
class WriteError(Error): ...
class Uh1hFitWarning(UserWarning): ...

class Record:
    source: str
    channels: pyarrow.Table
    maneuvers: List[Dict[str, Any]]
    warnings: List[str]
    metadata: Dict[str, str]

class FitResult:
    coefficients: Dict[str, Dict[str, Any]]
    residuals: Optional[pyarrow.Table]
    warnings: List[str]
    @property
    def converged(self) -> bool: ...
    @property
    def fitted_set(self) -> Optional[str]: ...
    @property
    def report(self) -> Optional[str]: ...
    @property
    def recording(self) -> Optional[str]: ...
    def to_dict(self) -> Dict[str, Any]: ...

class FreqResult:
    responses: List[Dict[str, Any]]
    report: Optional[str]
    warnings: List[str]
    def to_dict(self) -> Dict[str, Any]: ...

class ValidationResult:
    maneuvers: List[Dict[str, Any]]
    warnings: List[str]
    @property
    def passed(self) -> bool: ...
    @property
    def report(self) -> Optional[str]: ...
    @property
    def recording(self) -> Optional[str]: ...
    def to_dict(self) -> Dict[str, Any]: ...

def read(path: PathLike, map: Optional[PathLike] = None, rate_hz: float = 100.0, salvage: bool = False) -> Record: ...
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
) -> FitResult: ...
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
) -> Record: ...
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
) -> FreqResult: ...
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
) -> ValidationResult: ...
