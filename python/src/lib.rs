//! `uh1h_fit._native`: the library's verbs for Python.  Each function takes
//! the verb's arguments, runs the library's call with the GIL released (on a
//! worker thread, while this one watches for Ctrl-C), and returns what it
//! found as JSON text and Arrow streams; the Python package (`uh1h_fit/`)
//! turns those into its classes.  No verb's logic lives here.

// (a verb's error is moved once per call, never on a hot path)
#![allow(clippy::result_large_err)]

mod arrow;

use std::path::PathBuf;
use std::time::Duration;

use pyo3::exceptions::{PyException, PyKeyboardInterrupt, PyValueError};
use pyo3::prelude::*;
use uh1h_fit::fit::spec::{Domain, Method};
use uh1h_fit::record::FlightRecord;
use uh1h_fit::verbs::{ReadRequest, ReviewPlace, Said, VerbError};

pyo3::create_exception!(
    _native,
    Error,
    PyException,
    "Anything uh1h-fit refuses or fails at; the message is the CLI's one-line cause."
);
pyo3::create_exception!(
    _native,
    RecordError,
    Error,
    "A flight record that cannot be read, or whose instruments disagree with the kinematics."
);
pyo3::create_exception!(
    _native,
    CoefficientError,
    Error,
    "A coefficient set that cannot be loaded (a missing file, an unknown key, a value out of range)."
);
pyo3::create_exception!(_native, SpecError, Error, "A fit specification that cannot be loaded.");
pyo3::create_exception!(
    _native,
    FitError,
    Error,
    "A fit, trim, simulation or frequency analysis that failed or diverged."
);
pyo3::create_exception!(
    _native,
    WriteError,
    Error,
    "An output that cannot be written (or an accepted set that is not replaced unasked)."
);

/// The error as the CLI prints it: the cause chain on one line, in the
/// exception class of its kind.
fn py_err(e: VerbError) -> PyErr {
    let mut line = vec![e.to_string()];
    let mut source = std::error::Error::source(&e);
    while let Some(s) = source {
        line.push(s.to_string());
        source = s.source();
    }
    let msg = line.join(": ");
    use uh1h_fit::fit::FitError as F;
    use uh1h_fit::freq::sweep::FreqError as Q;
    match e {
        VerbError::Ingest(_) | VerbError::Compat(_) | VerbError::Refused { .. } => RecordError::new_err(msg),
        // (what a record lacks for the verb is the record's)
        VerbError::Fit(
            F::NoManeuvers { .. } | F::NoManeuversFound { .. } | F::OneCondition { .. } | F::NoOutputs { .. },
        )
        | VerbError::Fit(F::Frequency(Q::NoSweeps { .. }))
        | VerbError::Freq(Q::NoSweeps { .. }) => RecordError::new_err(msg),
        VerbError::Coeff(_) | VerbError::Loading(_) | VerbError::Fit(F::Coefficient(_) | F::Loading(_)) => {
            CoefficientError::new_err(msg)
        }
        // (a model file is the model and its fit's spec)
        VerbError::Spec(_) | VerbError::ModelFile(_) | VerbError::Fit(F::Spec(_)) => SpecError::new_err(msg),
        VerbError::Interrupted(_) | VerbError::Fit(F::Interrupted(_)) => PyKeyboardInterrupt::new_err(msg),
        VerbError::Fit(_)
        | VerbError::Diverged { .. }
        | VerbError::Freq(_)
        | VerbError::Model(_)
        | VerbError::Trim(_)
        | VerbError::Sim(_) => FitError::new_err(msg),
        VerbError::Write(_) | VerbError::Review(_) | VerbError::Export(_) | VerbError::Accepted(_) => {
            WriteError::new_err(msg)
        }
        VerbError::Request(_) => PyValueError::new_err(msg),
    }
}

/// What a verb said, as (kind, text) pairs.
type Heard = Vec<(&'static str, String)>;

/// A record for the package's `Record`: (source, channels stream, maneuvers
/// JSON, what was said, metadata JSON).
type RecordTuple = (String, Py<PyAny>, String, Heard, String);

fn hear(heard: &mut Heard) -> impl FnMut(Said) + '_ {
    |s| {
        let kind = match &s {
            Said::Warning(_) => "warning",
            Said::Note(_) => "note",
            Said::Progress(_) => "progress",
        };
        heard.push((kind, s.text().to_string()));
    }
}

/// `work` on a worker thread with the GIL released; this thread checks for
/// Python's signals every 50 ms, and on Ctrl-C asks the work to stop at its
/// next safe point (as SIGINT does the CLI), waits for it, and raises
/// KeyboardInterrupt.
fn interruptible<T: Send>(py: Python<'_>, work: impl FnOnce() -> Result<T, VerbError> + Send) -> PyResult<T> {
    let (outcome, interrupt) = py.detach(|| {
        std::thread::scope(|scope| {
            // (the worker says when it is done, so that the answer is not
            // kept waiting for the next look at the signals)
            let (done, finished) = std::sync::mpsc::channel::<()>();
            let handle = scope.spawn(move || {
                let out = work();
                let _ = done.send(());
                out
            });
            let mut interrupt: Option<PyErr> = None;
            while let Err(std::sync::mpsc::RecvTimeoutError::Timeout) = finished.recv_timeout(Duration::from_millis(50))
            {
                if interrupt.is_none()
                    && let Err(e) = Python::attach(|py| py.check_signals())
                {
                    uh1h_fit::interrupt::request(uh1h_fit::interrupt::SIGINT);
                    interrupt = Some(e);
                }
            }
            let outcome = handle.join();
            if interrupt.is_some() {
                uh1h_fit::interrupt::clear();
            }
            (outcome, interrupt)
        })
    });
    if let Some(e) = interrupt {
        return Err(e);
    }
    match outcome {
        Ok(r) => r.map_err(py_err),
        Err(_) => Err(Error::new_err("uh1h-fit panicked (a bug: please report it with the record)")),
    }
}

fn read_request(map: Option<PathBuf>, rate_hz: f64, salvage: bool) -> Result<ReadRequest, VerbError> {
    ReadRequest::new(map, rate_hz, salvage)
}

fn parse_enum<T: clap_like::Named>(value: Option<&str>, what: &str) -> PyResult<Option<T>> {
    match value {
        None => Ok(None),
        Some(v) => T::all().into_iter().find(|k| k.name() == v).map(Some).ok_or_else(|| {
            let names: Vec<&str> = T::all().iter().map(|k| k.name()).collect();
            PyValueError::new_err(format!("{what} `{v}` is not one of {}", names.join(", ")))
        }),
    }
}

/// The small enums the verbs take, by the names the CLI gives them.
mod clap_like {
    use uh1h_fit::fit::spec::{Domain, Method};
    use uh1h_fit::record::maneuver::Shape;

    pub trait Named: Sized + Copy {
        fn all() -> Vec<Self>;
        fn name(&self) -> &'static str;
    }
    impl Named for Domain {
        fn all() -> Vec<Self> {
            vec![Domain::Time, Domain::Frequency, Domain::Both]
        }
        fn name(&self) -> &'static str {
            Domain::name(*self)
        }
    }
    impl Named for Method {
        fn all() -> Vec<Self> {
            vec![Method::InputNoise, Method::OutputError, Method::FilterError]
        }
        fn name(&self) -> &'static str {
            Method::name(*self)
        }
    }
    impl Named for Shape {
        fn all() -> Vec<Self> {
            vec![Shape::Step, Shape::Doublet, Shape::Multistep3211, Shape::Other]
        }
        fn name(&self) -> &'static str {
            Shape::name(*self)
        }
    }
}

/// A record read: (source, channels stream, maneuvers JSON, warnings, metadata JSON).
#[pyfunction]
#[pyo3(signature = (path, map=None, rate_hz=100.0, salvage=false))]
fn read(py: Python<'_>, path: PathBuf, map: Option<PathBuf>, rate_hz: f64, salvage: bool) -> PyResult<RecordTuple> {
    let (record, maneuvers, warnings) = interruptible(py, move || {
        let record = read_request(map, rate_hz, salvage)?.read(&path)?;
        let detection = uh1h_fit::record::maneuver::detect_all(&record);
        let mut warnings: Heard = record.provenance.warnings.iter().map(|w| ("warning", w.clone())).collect();
        warnings.extend(detection.warnings.iter().map(|w| ("warning", w.clone())));
        Ok((record, detection.maneuvers, warnings))
    })?;
    record_tuple(py, record, &maneuvers, warnings)
}

fn record_tuple(
    py: Python<'_>,
    record: FlightRecord,
    maneuvers: &[uh1h_fit::record::maneuver::Maneuver],
    warnings: Heard,
) -> PyResult<RecordTuple> {
    let maneuvers = arrow::maneuvers_json(maneuvers);
    let metadata = serde_json::to_string(
        &record.metadata.to_pairs().into_iter().collect::<std::collections::BTreeMap<String, String>>(),
    )
    .unwrap_or_else(|_| "{}".into());
    let source = record.source.clone();
    let stream = arrow::Stream::new(arrow::record_table(record));
    Ok((source, Py::new(py, stream)?.into_any(), maneuvers, warnings, metadata))
}

/// A fit: (JSON summary, residuals stream or None, said).
#[pyfunction]
#[pyo3(signature = (path, spec=None, coeffs=None, name=None, method=None, domain=None, write=true, map=None,
    rate_hz=100.0, fits_dir=PathBuf::from("fits"), reports_dir=PathBuf::from("reports"), run=None, recording=true,
    force=false, no_compat=false, structure=None, sweeps=None, holdout=None, find_schedule=false,
    find_structure=false, weight_lb=None, cg_station_in=None, model=None))]
// Arguments: the Python signature's keyword arguments, one each.
#[allow(clippy::too_many_arguments)]
fn fit(
    py: Python<'_>,
    path: PathBuf,
    spec: Option<PathBuf>,
    coeffs: Option<PathBuf>,
    name: Option<String>,
    method: Option<&str>,
    domain: Option<&str>,
    write: bool,
    map: Option<PathBuf>,
    rate_hz: f64,
    fits_dir: PathBuf,
    reports_dir: PathBuf,
    run: Option<String>,
    recording: bool,
    force: bool,
    no_compat: bool,
    structure: Option<&str>,
    sweeps: Option<PathBuf>,
    holdout: Option<&str>,
    find_schedule: bool,
    find_structure: bool,
    weight_lb: Option<f64>,
    cg_station_in: Option<f64>,
    model: Option<PathBuf>,
) -> PyResult<(String, Option<Py<PyAny>>, Heard)> {
    let method: Option<Method> = parse_enum(method, "method")?;
    let domain: Option<Domain> = parse_enum(domain, "domain")?;
    let holdout = parse_enum(holdout, "holdout shape")?;
    let structure = match structure {
        Some(s) => Some(uh1h_fit::coeffs::Structure::parse_names(s).map_err(PyValueError::new_err)?),
        None => None,
    };
    let (json, residuals, heard) = interruptible(py, move || {
        let req = uh1h_fit::verbs::fit::FitRequest {
            file: path,
            read: read_request(map, rate_hz, false)?,
            spec,
            coeffs,
            weight_lb,
            cg_station_in,
            name,
            fits_dir,
            review: ReviewPlace { reports_dir, run, no_recording: !recording, ..ReviewPlace::default() },
            write,
            force,
            domain,
            method,
            no_compat,
            structure,
            sweeps,
            holdout,
            find_schedule,
            refit_all: false,
            find_structure,
            model,
        };
        let mut heard = Heard::new();
        let run = uh1h_fit::verbs::fit::run(&req, &|_| Vec::new(), &mut hear(&mut heard))?;
        let residuals = match &run.fitted {
            uh1h_fit::verbs::fit::Fitted::Time(t) => Some(arrow::residual_table(&t.result)),
            uh1h_fit::verbs::fit::Fitted::Model(m) => Some(arrow::residual_table(&m.result)),
            uh1h_fit::verbs::fit::Fitted::Frequency(_) => None,
        };
        Ok((run.to_json().to_string(), residuals, heard))
    })?;
    let residuals = match residuals {
        Some(r) => Some(Py::new(py, arrow::Stream::new(r))?.into_any()),
        None => None,
    };
    Ok((json, residuals, heard))
}

/// A simulation: the record tuple of [`read`] and the trim in words.
#[pyfunction]
#[pyo3(signature = (condition="hover".to_string(), steps=Vec::new(), coeffs=None, duration_s=12.0, dt_s=0.01,
    out=None, weight_lb=None, cg_station_in=None, density_altitude_ft=0.0, climb_fpm=0.0, sideslip_deg=0.0,
    hub_height_ft=None))]
// Arguments: the Python signature's keyword arguments, one each.
#[allow(clippy::too_many_arguments)]
fn simulate(
    py: Python<'_>,
    condition: String,
    steps: Vec<String>,
    coeffs: Option<PathBuf>,
    duration_s: f64,
    dt_s: f64,
    out: Option<PathBuf>,
    weight_lb: Option<f64>,
    cg_station_in: Option<f64>,
    density_altitude_ft: f64,
    climb_fpm: f64,
    sideslip_deg: f64,
    hub_height_ft: Option<f64>,
) -> PyResult<(RecordTuple, String)> {
    use uh1h_fit::verbs::simulate::{ConditionChoice, ModelChoice, SimRequest, parse_step};
    let (run, maneuvers) = interruptible(py, move || {
        let req = SimRequest {
            condition: ConditionChoice { condition, climb_fpm, sideslip_deg, hub_height_ft },
            model: ModelChoice { coeffs, weight_lb, cg_station_in, density_altitude_ft },
            steps: steps.iter().map(|s| parse_step(s)).collect::<Result<_, _>>()?,
            duration_s,
            dt_s,
            out,
            ..SimRequest::default()
        };
        let run = uh1h_fit::verbs::simulate::run(&req)?;
        let maneuvers = uh1h_fit::record::maneuver::detect(&run.record);
        Ok((run, maneuvers))
    })?;
    let trim = run.trim.clone();
    Ok((record_tuple(py, run.record, &maneuvers, Heard::new())?, trim))
}

/// A frequency analysis: (JSON responses, report path, said).
#[pyfunction]
#[pyo3(signature = (path, coeffs=None, map=None, rate_hz=100.0, report=true, reports_dir=PathBuf::from("reports"),
    run=None, weight_lb=None, cg_station_in=None))]
// Arguments: the Python signature's keyword arguments, one each.
#[allow(clippy::too_many_arguments)]
fn freq(
    py: Python<'_>,
    path: PathBuf,
    coeffs: Option<PathBuf>,
    map: Option<PathBuf>,
    rate_hz: f64,
    report: bool,
    reports_dir: PathBuf,
    run: Option<String>,
    weight_lb: Option<f64>,
    cg_station_in: Option<f64>,
) -> PyResult<(String, Option<String>, Heard)> {
    interruptible(py, move || {
        let req = uh1h_fit::verbs::freq::FreqRequest {
            file: path,
            read: read_request(map, rate_hz, false)?,
            coeffs,
            weight_lb,
            cg_station_in,
            review: ReviewPlace { reports_dir, run, ..ReviewPlace::default() },
            report,
            rrd: false,
        };
        let mut heard = Heard::new();
        let run = uh1h_fit::verbs::freq::run(&req, &mut hear(&mut heard))?;
        Ok((run.to_json().to_string(), run.report.map(|p| p.display().to_string()), heard))
    })
}

/// A validation: (JSON result, said).
#[pyfunction]
#[pyo3(signature = (path, coeffs=None, spec=None, map=None, rate_hz=100.0, reports_dir=PathBuf::from("reports"),
    run=None, recording=true, no_compat=false, weight_lb=None, cg_station_in=None, model=None))]
// Arguments: the Python signature's keyword arguments, one each.
#[allow(clippy::too_many_arguments)]
fn validate(
    py: Python<'_>,
    path: PathBuf,
    coeffs: Option<PathBuf>,
    spec: Option<PathBuf>,
    map: Option<PathBuf>,
    rate_hz: f64,
    reports_dir: PathBuf,
    run: Option<String>,
    recording: bool,
    no_compat: bool,
    weight_lb: Option<f64>,
    cg_station_in: Option<f64>,
    model: Option<PathBuf>,
) -> PyResult<(String, Heard)> {
    let (coeffs, model) = match (coeffs, model) {
        (Some(c), None) => (c, false),
        (None, Some(m)) => (m, true),
        _ => {
            return Err(PyValueError::new_err(
                "validate takes a coefficient set (coeffs) or a model file (model), one",
            ));
        }
    };
    interruptible(py, move || {
        let req = uh1h_fit::verbs::validate::ValidateRequest {
            file: path,
            read: read_request(map, rate_hz, false)?,
            coeffs,
            spec,
            weight_lb,
            cg_station_in,
            review: ReviewPlace { reports_dir, run, no_recording: !recording, ..ReviewPlace::default() },
            no_compat,
            model,
        };
        let mut heard = Heard::new();
        let json = if req.model {
            uh1h_fit::verbs::validate::run_model(&req, &mut hear(&mut heard))?.to_json()
        } else {
            uh1h_fit::verbs::validate::run(&req, &mut hear(&mut heard))?.to_json()
        };
        Ok((json.to_string(), heard))
    })
}

/// glibc's allocator as the CLI finds it in steady state.  A fit allocates
/// and frees the same large blocks (each maneuver's sensitivity matrix, a
/// megabyte or more) every iteration; in the CLI, glibc's dynamic mmap
/// threshold rises to their size after the first is freed, and they are
/// reused from the heap from then on.  In a Python process it stayed low
/// (measured: 157 000 page faults for the sample fit against the CLI's
/// 27 000, and +6-9 % wall time, nearly all in the kernel zeroing fresh
/// pages), so the thresholds are set to where the CLI's rise: 32 MiB for
/// mmap, twice that for returning the heap's top to the system.  A user's own
/// `MALLOC_MMAP_THRESHOLD_` / `MALLOC_TRIM_THRESHOLD_` / `MALLOC_TOP_PAD_` is
/// left alone.
fn tune_allocator() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        let own = ["MALLOC_MMAP_THRESHOLD_", "MALLOC_TRIM_THRESHOLD_", "MALLOC_TOP_PAD_", "MALLOC_MMAP_MAX_"]
            .iter()
            .any(|v| std::env::var_os(v).is_some());
        if !own {
            // SAFETY: mallopt only sets the allocator's tunables; both values
            // are within glibc's limits (the mmap threshold at its dynamic
            // maximum on 64-bit).
            unsafe {
                libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20);
                libc::mallopt(libc::M_TRIM_THRESHOLD, 64 << 20);
            }
        }
    }
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    tune_allocator();
    m.add_function(wrap_pyfunction!(read, m)?)?;
    m.add_function(wrap_pyfunction!(fit, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(freq, m)?)?;
    m.add_function(wrap_pyfunction!(validate, m)?)?;
    m.add_class::<arrow::Stream>()?;
    let py = m.py();
    m.add("Error", py.get_type::<Error>())?;
    m.add("RecordError", py.get_type::<RecordError>())?;
    m.add("CoefficientError", py.get_type::<CoefficientError>())?;
    m.add("SpecError", py.get_type::<SpecError>())?;
    m.add("FitError", py.get_type::<FitError>())?;
    m.add("WriteError", py.get_type::<WriteError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
