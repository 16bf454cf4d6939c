//! `trace.csv`: one line per control step, the columns of [`TraceRow`] in order.
//!
//! The header is [`header`], the names of [`TraceRow::COLUMNS`]; its first 15 columns are a
//! fixed interface for downstream tools.
//! Numbers are written in the shortest form that reads back to the same `f64` (so a round trip
//! is exact); NaN is written as `NaN` and infinities as `inf` / `-inf`, which
//! [`str::parse::<f64>`], Python's `float()` and pandas all read.

use std::fs::File;
use std::io::{BufWriter, Read, Write};
use std::path::Path;

use crate::{Error, Result};
use drift_io::trace::TraceRow;

/// The header line of `trace.csv`, without the line end.
#[must_use]
pub fn header() -> String {
    let names: Vec<&str> = TraceRow::COLUMNS.iter().map(|c| c.name).collect();
    names.join(",")
}

/// The sidecar of `trace.csv` that documents its columns.
pub const SCHEMA_FILE: &str = "trace.schema.json";

/// The document of [`SCHEMA_FILE`]: `trace.csv`'s columns in order, each with its unit and
/// what it holds.
#[must_use]
pub fn schema() -> serde_json::Value {
    let columns: Vec<serde_json::Value> = TraceRow::COLUMNS
        .iter()
        .map(|c| {
            serde_json::json!({
                "name": c.name,
                "unit": c.unit(),
                "description": c.description,
            })
        })
        .collect();
    serde_json::json!({
        "file": "trace.csv",
        "description": "One row per control step, the columns in this order. A value that does \
                        not exist (\"null\" in a description) is written NaN.",
        "columns": columns,
    })
}

/// Writes [`schema`] to `path`.
///
/// # Errors
/// [`Error::Io`] naming `path`.
pub fn write_schema(path: &Path) -> Result<()> {
    let text = serde_json::to_string_pretty(&schema()).unwrap_or_default() + "\n";
    std::fs::write(path, text).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Writes `rows` as CSV (with the [`header`] line) to any writer.
///
/// # Errors
/// The writer's I/O errors, as [`csv::Error`].
pub fn write_to<W: Write>(rows: &[TraceRow], writer: W) -> csv::Result<()> {
    let mut w = csv::WriterBuilder::new()
        .has_headers(true)
        .buffer_capacity(64 * 1024)
        .from_writer(writer);
    if rows.is_empty() {
        // serde writes the header with the first record; an empty trace still gets one.
        w.write_record(TraceRow::COLUMNS.iter().map(|c| c.name))?;
    }
    for row in rows {
        w.serialize(row)?;
    }
    w.flush()?;
    Ok(())
}

/// Writes `rows` to the CSV file `path` (created or truncated).
///
/// # Errors
/// [`Error::Csv`] naming `path` if the file cannot be created or written.
pub fn write_csv(rows: &[TraceRow], path: &Path) -> Result<()> {
    let file = File::create(path).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })?;
    write_to(rows, BufWriter::with_capacity(64 * 1024, file)).map_err(|source| Error::Csv {
        path: path.to_path_buf(),
        source,
    })
}

/// Reads rows written by [`write_to`] from any reader. The columns are matched by header
/// name, so the order of the columns in the file does not matter.
///
/// # Errors
/// Malformed CSV or a missing column, as [`csv::Error`].
pub fn read_from<R: Read>(reader: R) -> csv::Result<Vec<TraceRow>> {
    csv::Reader::from_reader(reader).deserialize().collect()
}

/// Reads the CSV file `path` written by [`write_csv`].
///
/// # Errors
/// [`Error::Io`] if the file cannot be opened, [`Error::Csv`] if its content is malformed;
/// both name `path`.
pub fn read_csv(path: &Path) -> Result<Vec<TraceRow>> {
    let file = File::open(path).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })?;
    read_from(std::io::BufReader::new(file)).map_err(|source| Error::Csv {
        path: path.to_path_buf(),
        source,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_schema_lists_the_header_in_order_with_units() {
        let schema = schema();
        let columns = schema["columns"].as_array().unwrap();
        let names: Vec<&str> = columns
            .iter()
            .map(|c| c["name"].as_str().unwrap())
            .collect();
        assert_eq!(names.join(","), header());
        for c in columns {
            assert!(!c["unit"].as_str().unwrap().is_empty(), "{c}");
        }
        assert_eq!(columns[0]["unit"], "s");
    }

    fn sample_rows() -> Vec<TraceRow> {
        (0..50)
            .map(|i| {
                let t = f64::from(i) * 0.01;
                TraceRow {
                    t,
                    x: -1.0 + 0.1 * t,
                    y: -11.0 + t.sin(),
                    yaw: 0.1 * t,
                    vx: 1.0 / 3.0,
                    vy: -2.5e-17,
                    yaw_rate: 1e300,
                    beta: -std::f64::consts::FRAC_PI_3,
                    steering: 0.05,
                    wheel_speed: 16.2,
                    kappa_est: if i < 10 { f64::NAN } else { 0.1 + t * 1e-3 },
                    kappa_ref: 0.1,
                    center_x: 0.0,
                    center_y: -0.0,
                    radius_ref: 10.0,
                    beta_ref: -1.1,
                    fit_center_x: if i < 10 { f64::NAN } else { 0.01 },
                    fit_center_y: if i == 20 { f64::INFINITY } else { -0.02 },
                    mu_est: if i == 21 { f64::NEG_INFINITY } else { 0.35 },
                    applied_steering: if i < 3 { 0.0 } else { 0.049 },
                    applied_wheel_speed: if i == 22 { f64::NAN } else { 16.1 },
                    lateral_error: if i < 5 { f64::NAN } else { -0.25 * t },
                    path_progress: 3.5 * t,
                    pose_time: t - 0.012,
                    poses: if i < 2 { f64::NAN } else { f64::from(i) },
                }
            })
            .collect()
    }

    /// Bitwise equality, so that NaN == NaN and 0.0 != -0.0.
    fn same_bits(a: &TraceRow, b: &TraceRow) -> bool {
        let fields = |r: &TraceRow| {
            (TraceRow::COLUMNS.iter())
                .map(|c| (c.value)(r).to_bits())
                .collect::<Vec<_>>()
        };
        fields(a) == fields(b)
    }

    #[test]
    fn round_trip_through_a_file_is_exact() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("trace.csv");
        let rows = sample_rows();
        write_csv(&rows, &path).unwrap();

        let text = std::fs::read_to_string(&path).unwrap();
        let mut lines = text.lines();
        assert_eq!(lines.next(), Some(header().as_str()));
        assert_eq!(text.lines().count(), rows.len() + 1);
        assert!(text.contains(",NaN,"), "NaN is written as NaN");
        assert!(text.contains(",inf,") && text.contains(",-inf"));

        let back = read_csv(&path).unwrap();
        assert_eq!(back.len(), rows.len());
        for (a, b) in rows.iter().zip(&back) {
            assert!(same_bits(a, b), "{a:?} != {b:?}");
        }
    }

    #[test]
    fn header_starts_with_the_required_interface() {
        let required = "t,x,y,psi,vx,vy,yaw_rate,beta,delta,omega,kappa_est,kappa_ref,\
                        center_x,center_y,radius_ref";
        assert!(header().starts_with(required));
        assert_eq!(header().split(',').count(), TraceRow::COLUMNS.len());
        // The header serde writes (from the struct) is the documented one.
        let mut buf = Vec::new();
        write_to(&[TraceRow::default()], &mut buf).unwrap();
        assert_eq!(
            String::from_utf8(buf).unwrap().lines().next(),
            Some(header().as_str())
        );
    }

    #[test]
    fn a_trace_without_the_applied_columns_reads_them_as_nan() {
        // trace.csv as written before the actuators and the paths: the first 19 columns.
        let mut buf = Vec::new();
        write_to(&sample_rows(), &mut buf).unwrap();
        let text = String::from_utf8(buf).unwrap();
        let old: String = text
            .lines()
            .map(|l| l.split(',').take(19).collect::<Vec<_>>().join(",") + "\n")
            .collect();
        let names: Vec<&str> = TraceRow::COLUMNS[..19].iter().map(|c| c.name).collect();
        assert_eq!(old.lines().next(), Some(names.join(",").as_str()));
        let back = read_from(old.as_bytes()).unwrap();
        assert_eq!(back.len(), sample_rows().len());
        for (a, b) in sample_rows().iter().zip(&back) {
            assert!(b.applied_steering.is_nan() && b.applied_wheel_speed.is_nan());
            assert!(b.lateral_error.is_nan() && b.path_progress.is_nan());
            assert_eq!(a.mu_est.to_bits(), b.mu_est.to_bits());
        }
    }

    #[test]
    fn empty_trace_gets_a_header() {
        let mut buf = Vec::new();
        write_to(&[], &mut buf).unwrap();
        assert_eq!(String::from_utf8(buf).unwrap(), format!("{}\n", header()));
        assert!(
            read_from(format!("{}\n", header()).as_bytes())
                .unwrap()
                .is_empty()
        );
    }

    #[test]
    fn errors_name_the_path() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("no-such-dir").join("trace.csv");
        let err = write_csv(&sample_rows(), &path).unwrap_err();
        assert!(err.to_string().contains("no-such-dir"), "{err}");
        let err = read_csv(&path).unwrap_err();
        assert!(err.to_string().contains("trace.csv"), "{err}");

        let bad = dir.path().join("bad.csv");
        std::fs::write(&bad, "t,x\n1,2\n").unwrap();
        let err = read_csv(&bad).unwrap_err();
        assert!(matches!(err, Error::Csv { .. }));
        assert!(err.to_string().contains("bad.csv"), "{err}");
    }
}
