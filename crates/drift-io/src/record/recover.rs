//! Recovering the log of a process that died: `<path>.partial` holds every chunk flushed
//! before the end (a valid record structure up to the last flush, then a chunk cut short), but
//! no summary or footer, so a seeking reader cannot open it. [`recover`] reads its records in
//! order, checking each chunk's CRC, up to the first one that does not read, and writes them
//! to a complete MCAP file (summary, indexes, footer) that any reader opens.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use mcap::read::{ChunkFlattener, Options};
use mcap::records::Record;
use mcap::{WriteOptions, Writer};

use crate::{Error, Result};

/// What [`recover`] copied.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Recovered {
    /// Messages copied per topic.
    pub counts: BTreeMap<String, u64>,
    /// Log time of the last message copied \[s\] (0 if none).
    pub last_time: f64,
    /// Why reading stopped before the file's end, if it did (the chunk cut short by the
    /// crash).
    pub stopped_by: Option<String>,
}

/// Copies every message, schema, channel and metadata record of the damaged or unfinished
/// MCAP file `from` that reads up to its first unreadable record into a complete MCAP file at
/// `to`.
///
/// # Errors
/// [`Error::Io`] if `from` cannot be read or `to` created; [`Error::Mcap`] if `from` is no
/// MCAP file at all or writing `to` fails.
pub fn recover(from: &Path, to: &Path) -> Result<Recovered> {
    let bytes = std::fs::read(from).map_err(|source| Error::Io {
        path: from.to_owned(),
        source,
    })?;
    let mcap_error = |path: &Path| {
        let path: PathBuf = path.to_owned();
        move |source| Error::Mcap { path, source }
    };
    let records = ChunkFlattener::new_with_options(
        &bytes,
        Options::IgnoreEndMagic | Options::ValidateChunkCrcs,
    )
    .map_err(mcap_error(from))?;
    let file = File::create(to).map_err(|source| Error::Io {
        path: to.to_owned(),
        source,
    })?;
    let mut writer: Writer<BufWriter<File>> = WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .profile("")
        .create(BufWriter::new(file))
        .map_err(mcap_error(to))?;
    let mut recovered = Recovered::default();
    // The source file's IDs to the new file's, and channel IDs to topics.
    let mut schemas = BTreeMap::new();
    let mut channels: BTreeMap<u16, (u16, String)> = BTreeMap::new();
    for record in records {
        let record = match record {
            Ok(record) => record,
            Err(e) => {
                recovered.stopped_by = Some(e.to_string());
                break;
            }
        };
        match record {
            Record::Schema { header, data } => {
                let id = writer
                    .add_schema(&header.name, &header.encoding, &data)
                    .map_err(mcap_error(to))?;
                schemas.insert(header.id, id);
            }
            Record::Channel(c) => {
                let schema = if c.schema_id == 0 {
                    0
                } else {
                    *schemas.get(&c.schema_id).unwrap_or(&0)
                };
                let id = writer
                    .add_channel(schema, &c.topic, &c.message_encoding, &c.metadata)
                    .map_err(mcap_error(to))?;
                channels.insert(c.id, (id, c.topic));
            }
            Record::Message { mut header, data } => {
                let Some((id, topic)) = channels.get(&header.channel_id) else {
                    recovered.stopped_by = Some(format!(
                        "a message on unknown channel {}",
                        header.channel_id
                    ));
                    break;
                };
                header.channel_id = *id;
                writer
                    .write_to_known_channel(&header, &data)
                    .map_err(mcap_error(to))?;
                *recovered.counts.entry(topic.clone()).or_default() += 1;
                #[expect(clippy::cast_precision_loss, reason = "nanoseconds of a run")]
                let t = header.log_time as f64 * 1e-9;
                recovered.last_time = recovered.last_time.max(t);
            }
            Record::Metadata(m) => writer.write_metadata(&m).map_err(mcap_error(to))?,
            _ => {}
        }
    }
    writer.finish().map_err(mcap_error(to))?;
    Ok(recovered)
}
