//! Reading a log's trace back: the `/trace` rows of an MCAP file written by [`McapRecorder`]
//! (the simulator's and the car's logs share the schema).
//!
//! [`McapRecorder`]: super::McapRecorder

use std::collections::BTreeMap;
use std::path::Path;

use serde::Deserialize as _;
use serde::de::value::MapDeserializer;

use super::TOPIC_TRACE;
use crate::trace::TraceRow;
use crate::{Error, Result};

/// The `/trace` rows of the MCAP log at `path`, in the order written. A `null` (the JSON form
/// of NaN) reads as NaN; a column missing from a row reads as its serde default where it has
/// one (the applied actuation of older logs: NaN).
///
/// # Errors
/// [`Error::Io`] if the file cannot be read; [`Error::Mcap`] if it is not a readable MCAP
/// file; [`Error::Schema`] if it has no `/trace` topic or a message is not a trace row.
pub fn read_trace(path: &Path) -> Result<Vec<TraceRow>> {
    let bytes = std::fs::read(path).map_err(|source| Error::Io {
        path: path.to_owned(),
        source,
    })?;
    let schema = |message: String| Error::Schema {
        path: path.to_owned(),
        message,
    };
    let stream = mcap::MessageStream::new(&bytes).map_err(|source| Error::Mcap {
        path: path.to_owned(),
        source,
    })?;
    let mut rows = Vec::new();
    for message in stream {
        let message = message.map_err(|source| Error::Mcap {
            path: path.to_owned(),
            source,
        })?;
        if message.channel.topic != TOPIC_TRACE {
            continue;
        }
        let fields: BTreeMap<String, Option<f64>> = serde_json::from_slice(&message.data)
            .map_err(|e| schema(format!("a `{TOPIC_TRACE}` message is not a trace row: {e}")))?;
        let values = fields
            .into_iter()
            .map(|(key, value)| (key, value.unwrap_or(f64::NAN)));
        let row = TraceRow::deserialize(MapDeserializer::<_, serde::de::value::Error>::new(values))
            .map_err(|e| schema(format!("a `{TOPIC_TRACE}` message is not a trace row: {e}")))?;
        rows.push(row);
    }
    if rows.is_empty() {
        return Err(schema(format!(
            "no `{TOPIC_TRACE}` messages (not a drift log?)"
        )));
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::McapRecorder;

    #[test]
    fn rows_read_back_as_written_with_nan_for_null() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("log.mcap");
        let mut log = McapRecorder::create(&path).unwrap();
        let rows: Vec<TraceRow> = (0..5)
            .map(|i| TraceRow {
                t: f64::from(i) * 0.01,
                x: 0.1 * f64::from(i),
                yaw: -0.3,
                kappa_est: f64::NAN,
                applied_steering: 0.2,
                ..TraceRow::default()
            })
            .collect();
        for row in &rows {
            log.write_step(row, &()).unwrap();
        }
        log.finish().unwrap();
        let back = read_trace(&path).unwrap();
        assert_eq!(back.len(), rows.len());
        for (a, b) in rows.iter().zip(&back) {
            for column in TraceRow::COLUMNS {
                let (a, b) = ((column.value)(a), (column.value)(b));
                assert!(a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()));
            }
        }
    }

    #[test]
    fn a_file_that_is_not_a_log_is_named_in_the_error() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("notes.mcap");
        std::fs::write(&path, b"not an mcap file").unwrap();
        let e = read_trace(&path).unwrap_err().to_string();
        assert!(e.contains("notes.mcap"), "{e}");
        let missing = dir.path().join("missing.mcap");
        assert!(
            read_trace(&missing)
                .unwrap_err()
                .to_string()
                .contains("missing.mcap")
        );
    }
}
