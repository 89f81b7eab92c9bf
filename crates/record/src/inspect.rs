//! [`inspect`]: summarise a recording, validating it from start to end.

use crate::RecordError;
use crate::recorder::topics;
use mcap::records::Record;
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt;
use std::io::Read;
use std::path::{Path, PathBuf};

/// One topic of a recording.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TopicSummary {
    pub topic: String,
    /// Schema name (`foxglove.RawImage`, `simrun.Outcome`, ...); empty for a schemaless channel.
    pub schema: String,
    /// Schema encoding (`protobuf`, `jsonschema`).
    pub schema_encoding: String,
    /// Message encoding (`protobuf`, `json`).
    pub message_encoding: String,
    pub messages: u64,
}

/// What [`inspect`] found in a recording.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RecordingSummary {
    pub path: PathBuf,
    pub bytes: u64,
    /// Topics sorted by name.
    pub topics: Vec<TopicSummary>,
    pub messages: u64,
    pub chunks: u64,
    /// First and last message log time (simulation time, ns); 0 when there are no messages.
    pub start_ns: u64,
    pub end_ns: u64,
    /// `end - start` in seconds.
    pub duration_s: f64,
    /// The `simrun` metadata record (world, seed, digest, start, goal and the caller's meta).
    pub metadata: BTreeMap<String, String>,
    /// The last `/outcome` message, parsed; `None` when the flight was not finished.
    pub outcome: Option<serde_json::Value>,
}

impl fmt::Display for RecordingSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "recording  {}", self.path.display())?;
        writeln!(
            f,
            "size       {:.1} MiB, {} chunks, {} messages",
            self.bytes as f64 / (1 << 20) as f64,
            self.chunks,
            self.messages
        )?;
        writeln!(
            f,
            "time       {:.3} s .. {:.3} s (duration {:.3} s, simulation time)",
            self.start_ns as f64 * 1e-9,
            self.end_ns as f64 * 1e-9,
            self.duration_s
        )?;
        for (k, v) in &self.metadata {
            writeln!(f, "meta       {k} = {v}")?;
        }
        let w = self.topics.iter().map(|t| t.topic.len()).max().unwrap_or(5);
        let ws = self
            .topics
            .iter()
            .map(|t| t.schema.len())
            .max()
            .unwrap_or(6);
        writeln!(
            f,
            "{:<w$}  {:<ws$}  {:>8}  encoding",
            "topic", "schema", "messages"
        )?;
        for t in &self.topics {
            writeln!(
                f,
                "{:<w$}  {:<ws$}  {:>8}  {}",
                t.topic, t.schema, t.messages, t.message_encoding
            )?;
        }
        match &self.outcome {
            Some(o) => writeln!(f, "outcome    {o}"),
            None => writeln!(f, "outcome    (none: flight not finished)"),
        }
    }
}

/// Largest record or chunk (compressed or not) accepted, so a corrupt length cannot exhaust memory.
const RECORD_LIMIT: usize = 1 << 30;

/// Read a whole recording, validating every record, chunk CRC and the summary, and summarise it.
/// A truncated, corrupt or non-MCAP file is a [`RecordError::Corrupt`] naming the file.
pub fn inspect(path: &Path) -> Result<RecordingSummary, RecordError> {
    let mut file = std::fs::File::open(path).map_err(|e| RecordError::io(path, e))?;
    let bytes = file.metadata().map_err(|e| RecordError::io(path, e))?.len();
    let corrupt = |message: String| RecordError::Corrupt {
        path: path.to_owned(),
        message,
    };
    // The reader is written not to panic on bad input; the guard makes sure a bug there still ends as
    // an error naming the file.
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        scan(&mut file, path, bytes)
    }));
    match result {
        Ok(r) => r,
        Err(_) => Err(corrupt("reader failed on malformed data".into())),
    }
}

struct ChannelInfo {
    topic: String,
    schema_id: u16,
    message_encoding: String,
}

fn scan(
    file: &mut std::fs::File,
    path: &Path,
    bytes: u64,
) -> Result<RecordingSummary, RecordError> {
    let corrupt = |message: String| RecordError::Corrupt {
        path: path.to_owned(),
        message,
    };
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_validate_chunk_crcs(true)
            .with_validate_data_section_crc(true)
            .with_validate_summary_section_crc(true)
            .with_check_finishes_after_end_magic(true)
            .with_record_length_limit(RECORD_LIMIT),
    );
    let mut schemas: BTreeMap<u16, (String, String)> = BTreeMap::new();
    let mut channels: BTreeMap<u16, ChannelInfo> = BTreeMap::new();
    let mut counts: BTreeMap<u16, u64> = BTreeMap::new();
    let mut metadata = BTreeMap::new();
    let mut stats = None;
    let mut outcome: Option<Vec<u8>> = None;
    let mut outcome_channel: Option<u16> = None;
    let (mut start, mut end) = (u64::MAX, 0u64);
    let (mut footer, mut data_end, mut header) = (false, false, false);
    let mut chunks = 0u64;
    let mut messages = 0u64;
    while let Some(event) = reader.next_event() {
        match event.map_err(|e| corrupt(e.to_string()))? {
            LinearReadEvent::ReadRequest(need) => {
                let n = file
                    .read(reader.insert(need))
                    .map_err(|e| RecordError::io(path, e))?;
                reader.notify_read(n);
            }
            LinearReadEvent::Record { opcode, data } => {
                let record =
                    mcap::parse_record(opcode, data).map_err(|e| corrupt(e.to_string()))?;
                match record {
                    Record::Header(_) => header = true,
                    Record::Schema { header, .. } => {
                        schemas.insert(header.id, (header.name, header.encoding));
                    }
                    Record::Channel(c) => {
                        if c.topic == topics::OUTCOME {
                            outcome_channel = Some(c.id);
                        }
                        channels.insert(
                            c.id,
                            ChannelInfo {
                                topic: c.topic,
                                schema_id: c.schema_id,
                                message_encoding: c.message_encoding,
                            },
                        );
                    }
                    Record::Message { header, data } => {
                        if !channels.contains_key(&header.channel_id) {
                            return Err(corrupt(format!(
                                "message on unknown channel {}",
                                header.channel_id
                            )));
                        }
                        *counts.entry(header.channel_id).or_default() += 1;
                        messages += 1;
                        start = start.min(header.log_time);
                        end = end.max(header.log_time);
                        if Some(header.channel_id) == outcome_channel {
                            outcome = Some(data.into_owned());
                        }
                    }
                    Record::Metadata(m) if m.name == "simrun" => metadata = m.metadata,
                    Record::Statistics(s) => stats = Some(s),
                    Record::DataEnd(_) => data_end = true,
                    Record::Footer(_) => footer = true,
                    Record::ChunkIndex(_) => chunks += 1,
                    _ => {}
                }
            }
        }
    }
    if !header {
        return Err(corrupt("no header record".into()));
    }
    if !data_end || !footer {
        return Err(corrupt(
            "truncated: the file ends before its summary and footer (was the recorder closed?)"
                .into(),
        ));
    }
    for (id, c) in &channels {
        if c.schema_id != 0 && !schemas.contains_key(&c.schema_id) {
            return Err(corrupt(format!(
                "channel {id} ({}) refers to missing schema {}",
                c.topic, c.schema_id
            )));
        }
    }
    if let Some(s) = &stats {
        if s.message_count != messages {
            return Err(corrupt(format!(
                "statistics say {} messages, the data section holds {messages}",
                s.message_count
            )));
        }
        for (id, n) in &s.channel_message_counts {
            let got = counts.get(id).copied().unwrap_or(0);
            if got != *n {
                return Err(corrupt(format!(
                    "statistics say channel {id} has {n} messages, the data section holds {got}"
                )));
            }
        }
    }
    let outcome = match outcome {
        Some(d) => Some(
            serde_json::from_slice(&d)
                .map_err(|e| corrupt(format!("/outcome message is not JSON: {e}")))?,
        ),
        None => None,
    };
    let mut topics: Vec<TopicSummary> = channels
        .iter()
        .map(|(id, c)| {
            let (schema, schema_encoding) = schemas.get(&c.schema_id).cloned().unwrap_or_default();
            TopicSummary {
                topic: c.topic.clone(),
                schema,
                schema_encoding,
                message_encoding: c.message_encoding.clone(),
                messages: counts.get(id).copied().unwrap_or(0),
            }
        })
        .collect();
    topics.sort_by(|a, b| a.topic.cmp(&b.topic));
    if messages == 0 {
        start = 0;
    }
    Ok(RecordingSummary {
        path: path.to_owned(),
        bytes,
        topics,
        messages,
        chunks,
        start_ns: start,
        end_ns: end,
        duration_s: end.saturating_sub(start) as f64 * 1e-9,
        metadata,
        outcome,
    })
}
