//! Tables handed to Python through the Arrow C stream interface (the
//! PyCapsule protocol, `__arrow_c_stream__`): pyarrow, polars and duckdb take
//! them without a copy.  The columns are built once from the library's
//! vectors, in the record's units (the channel names carry them).

use polars_arrow::array::{Array, PrimitiveArray, StructArray, Utf8Array};
use polars_arrow::datatypes::{ArrowDataType, Field};
use polars_arrow::ffi::{ArrowArrayStream, export_iterator};
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::types::PyCapsule;
use uh1h_fit::fit::FitResult;
use uh1h_fit::record::FlightRecord;
use uh1h_fit::record::maneuver::Maneuver;

/// A table: its columns, by name, all of one length.
pub struct Table {
    columns: Vec<(String, Box<dyn Array>)>,
    rows: usize,
}

impl Table {
    fn new(rows: usize) -> Self {
        Self { columns: Vec::new(), rows }
    }

    fn f64(&mut self, name: &str, values: Vec<f64>) {
        self.columns.push((name.to_string(), Box::new(PrimitiveArray::<f64>::from_vec(values))));
    }

    fn text(&mut self, name: &str, values: impl Iterator<Item = String>) {
        self.columns.push((name.to_string(), Box::new(Utf8Array::<i64>::from_iter_values(values))));
    }

    /// The table as one record batch on an Arrow C stream.
    fn export(self) -> ArrowArrayStream {
        let fields: Vec<Field> =
            self.columns.iter().map(|(n, a)| Field::new(n.as_str().into(), a.dtype().clone(), false)).collect();
        let dtype = ArrowDataType::Struct(fields);
        let arrays: Vec<Box<dyn Array>> = self.columns.into_iter().map(|(_, a)| a).collect();
        let batch = StructArray::new(dtype.clone(), self.rows, arrays, None);
        let batch: Box<dyn Array> = Box::new(batch);
        export_iterator(Box::new(std::iter::once(Ok(batch))), Field::new("".into(), dtype, false))
    }
}

/// The C stream, movable to the thread that hands it to Python; transparent,
/// so that the capsule's pointer is the stream's (its field is read there, by
/// the consumer).
#[repr(transparent)]
#[allow(dead_code)]
struct SendStream(ArrowArrayStream);

// SAFETY: the stream owns its batch and schema (no thread-bound state); it is
// read by one consumer at a time, the one that took it from the capsule.
unsafe impl Send for SendStream {}

/// A table waiting for its consumer: `pyarrow.table(stream)` (or polars,
/// duckdb) calls `__arrow_c_stream__` once and owns the data from then on.
#[pyclass(module = "uh1h_fit._native")]
pub struct Stream {
    table: Option<Table>,
}

// SAFETY: the table's arrays are immutable buffers, owned by it alone.
unsafe impl Send for Table {}
unsafe impl Sync for Table {}

impl Stream {
    pub fn new(table: Table) -> Self {
        Self { table: Some(table) }
    }
}

#[pymethods]
impl Stream {
    /// The Arrow PyCapsule protocol: the table as an `arrow_array_stream`
    /// capsule (a requested schema is not honoured: the columns are f64 and
    /// text as they are).
    #[pyo3(signature = (requested_schema=None))]
    fn __arrow_c_stream__<'py>(
        &mut self,
        py: Python<'py>,
        requested_schema: Option<Py<PyAny>>,
    ) -> PyResult<Bound<'py, PyCapsule>> {
        let _ = requested_schema;
        let table = self.table.take().ok_or_else(|| PyRuntimeError::new_err("the table's stream was already taken"))?;
        let stream = SendStream(table.export());
        // (the stream struct itself at the capsule's pointer, as the protocol
        // reads it; dropped, i.e. released, with the capsule unless consumed)
        PyCapsule::new_with_value(py, stream, c"arrow_array_stream")
    }
}

/// `record`'s channels: `time_s`, then every channel in the record's units.
pub fn record_table(record: FlightRecord) -> Table {
    let mut t = Table::new(record.t_s.len());
    t.f64("time_s", record.t_s);
    for (ch, values) in record.channels {
        let k = ch.record_per_model();
        let values = if k == 1.0 { values } else { values.into_iter().map(|v| v * k).collect() };
        t.f64(ch.name(), values);
    }
    t
}

/// The fit's time histories, maneuver after maneuver: `maneuver`, `time_s`,
/// and for each output `<channel>` (measured), `<channel>_model` (the fitted
/// model) and `<channel>_residual` (their difference), in the record's units.
pub fn residual_table<S>(r: &FitResult<S>) -> Table {
    let rows: usize = r.maneuvers.iter().map(|m| m.trace.t_s.len()).sum();
    let mut t = Table::new(rows);
    t.text(
        "maneuver",
        r.maneuvers.iter().flat_map(|m| std::iter::repeat_n(m.maneuver.name.clone(), m.trace.t_s.len())),
    );
    t.f64("time_s", r.maneuvers.iter().flat_map(|m| m.trace.t_s.iter().copied()).collect());
    for (k, ch) in r.outputs.iter().enumerate() {
        let scale = ch.record_per_model();
        let series = |pick: &dyn Fn(&uh1h_fit::fit::result::Trace, usize) -> f64| -> Vec<f64> {
            r.maneuvers
                .iter()
                .flat_map(|m| (0..m.trace.t_s.len()).map(move |i| (m, i)))
                .map(|(m, i)| pick(&m.trace, i) * scale)
                .collect()
        };
        t.f64(ch.name(), series(&|tr, i| tr.measured[k][i]));
        t.f64(&format!("{}_model", ch.name()), series(&|tr, i| tr.fitted[k][i]));
        t.f64(&format!("{}_residual", ch.name()), series(&|tr, i| tr.measured[k][i] - tr.fitted[k][i]));
    }
    t
}

/// The maneuvers as a JSON list of objects, as `inspect --json` gives them.
pub fn maneuvers_json(maneuvers: &[Maneuver]) -> String {
    uh1h_fit::json::value(&maneuvers.iter().map(Maneuver::json).collect::<Vec<_>>()).to_string()
}
