//! `seastate inspect`: what a recording holds, per topic, for a person or a script.
//!
//! The core ([`TopicStats`]) summarises decoded messages without any I/O; [`inspect_recording`]
//! is the adapter that feeds it from a [`Recording`].

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;

use serde::Serialize;

use crate::recording::{ChunkFigures, ReadMode, Recording, RecordingError, Selection};
use crate::schema::{self, Validator, MESSAGE_ENCODING, SCHEMA_ENCODING};

/// Numeric leaves summarised per topic at most; wider messages are cut.
const MAX_LEAVES: usize = 64;
/// Distinct values of a string leaf listed at most.
const MAX_STRINGS: usize = 4;
/// Numeric leaves shown on the one-line summary.
const LINE_LEAVES: usize = 6;

/// Running mean, variance (Welford) and range of one numeric field.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Moments {
    /// Number of values added.
    pub n: u64,
    /// Mean of the values, in the field's unit.
    pub mean: f64,
    m2: f64,
    /// Smallest value, in the field's unit (0 before any).
    pub min: f64,
    /// Largest value, in the field's unit (0 before any).
    pub max: f64,
}

impl Moments {
    /// Adds the value `x`.
    pub fn push(&mut self, x: f64) {
        if self.n == 0 {
            self.min = x;
            self.max = x;
        }
        self.n += 1;
        let d = x - self.mean;
        self.mean += d / self.n as f64;
        self.m2 += d * (x - self.mean);
        self.min = self.min.min(x);
        self.max = self.max.max(x);
    }

    /// Population standard deviation.
    pub fn std(&self) -> f64 {
        if self.n == 0 {
            0.0
        } else {
            (self.m2 / self.n as f64).sqrt()
        }
    }
}

/// Summary statistics of one field, as reported.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FieldSummary {
    /// Path of the field in the message (`a.z`, `p[1]`).
    pub field: String,
    /// Number of values summarised.
    pub count: u64,
    /// Mean, in the field's unit.
    pub mean: f64,
    /// Population standard deviation, in the field's unit.
    pub std: f64,
    /// Smallest value, in the field's unit.
    pub min: f64,
    /// Largest value, in the field's unit.
    pub max: f64,
}

/// Accumulates what the messages of one topic say.
#[derive(Debug, Clone, Default)]
pub struct TopicStats {
    /// Number of messages counted.
    pub count: u64,
    /// Earliest log time counted \[ns\].
    pub first: Option<u64>,
    /// Latest log time counted \[ns\].
    pub last: Option<u64>,
    numbers: BTreeMap<String, Moments>,
    strings: BTreeMap<String, BTreeSet<String>>,
    cut_fields: bool,
}

/// Field paths in the order a person counts: `p[1]` before `p[10]`, digit runs compared as
/// numbers, the rest as text.
pub fn natural_cmp(a: &str, b: &str) -> std::cmp::Ordering {
    fn runs(s: &str) -> impl Iterator<Item = &str> {
        let mut rest = s;
        std::iter::from_fn(move || {
            let first = rest.chars().next()?;
            let digit = first.is_ascii_digit();
            let end = rest
                .find(|c: char| c.is_ascii_digit() != digit)
                .unwrap_or(rest.len());
            let (run, tail) = rest.split_at(end);
            rest = tail;
            Some(run)
        })
    }
    let (mut x, mut y) = (runs(a), runs(b));
    loop {
        match (x.next(), y.next()) {
            (None, None) => return std::cmp::Ordering::Equal,
            (None, Some(_)) => return std::cmp::Ordering::Less,
            (Some(_), None) => return std::cmp::Ordering::Greater,
            (Some(p), Some(q)) => {
                let numeric = p.starts_with(|c: char| c.is_ascii_digit())
                    && q.starts_with(|c: char| c.is_ascii_digit());
                let order = if numeric {
                    let (p, q) = (p.trim_start_matches('0'), q.trim_start_matches('0'));
                    p.len().cmp(&q.len()).then_with(|| p.cmp(q))
                } else {
                    p.cmp(q)
                };
                if order.is_ne() {
                    return order;
                }
            }
        }
    }
}

fn is_time(map: &serde_json::Map<String, serde_json::Value>) -> bool {
    map.len() == 2 && map.contains_key("sec") && map.contains_key("nsec")
}

impl TopicStats {
    /// Counts a message at `log_time` without looking inside it.
    pub fn count(&mut self, log_time: u64) {
        self.count += 1;
        self.first = Some(self.first.map_or(log_time, |f| f.min(log_time)));
        self.last = Some(self.last.map_or(log_time, |l| l.max(log_time)));
    }

    /// Adds the leaves of a decoded message (times `{sec, nsec}` are left out).
    pub fn add_fields(&mut self, value: &serde_json::Value) {
        self.walk(String::new(), value);
    }

    fn walk(&mut self, path: String, v: &serde_json::Value) {
        use serde_json::Value as V;
        match v {
            V::Number(n) => {
                if let Some(x) = n.as_f64() {
                    if self.numbers.len() < MAX_LEAVES || self.numbers.contains_key(&path) {
                        self.numbers.entry(path).or_default().push(x);
                    } else {
                        self.cut_fields = true;
                    }
                }
            }
            V::String(s) => {
                let set = self.strings.entry(path).or_default();
                if set.len() <= MAX_STRINGS {
                    set.insert(s.clone());
                }
            }
            V::Bool(b) => {
                let set = self.strings.entry(path).or_default();
                set.insert(b.to_string());
            }
            V::Array(items) => {
                for (i, item) in items.iter().enumerate() {
                    self.walk(format!("{path}[{i}]"), item);
                }
            }
            V::Object(map) if is_time(map) => {}
            V::Object(map) => {
                for (k, item) in map {
                    let p = if path.is_empty() {
                        k.clone()
                    } else {
                        format!("{path}.{k}")
                    };
                    self.walk(p, item);
                }
            }
            V::Null => {}
        }
    }

    /// Messages per second over the topic's span.
    pub fn rate_hz(&self) -> Option<f64> {
        match (self.first, self.last) {
            (Some(a), Some(b)) if b > a && self.count > 1 => {
                Some((self.count - 1) as f64 / ((b - a) as f64 * 1e-9))
            }
            _ => None,
        }
    }

    /// The numeric fields, in natural order.
    fn numbers(&self) -> Vec<(&String, &Moments)> {
        let mut v: Vec<_> = self.numbers.iter().collect();
        v.sort_by(|a, b| natural_cmp(a.0, b.0));
        v
    }

    /// Summaries of the numeric fields, in natural order ([`natural_cmp`]).
    pub fn fields(&self) -> Vec<FieldSummary> {
        self.numbers()
            .into_iter()
            .map(|(k, m)| FieldSummary {
                field: k.clone(),
                count: m.n,
                mean: m.mean,
                std: m.std(),
                min: m.min,
                max: m.max,
            })
            .collect()
    }

    /// One line a person reads: the fields that vary as mean ± std [min, max], then the
    /// constant ones with their value, then the values of string fields.
    pub fn summary_line(&self) -> String {
        let mut parts: Vec<String> = self
            .strings
            .iter()
            .map(|(k, vals)| {
                let mut v: Vec<_> = vals.iter().take(MAX_STRINGS).cloned().collect();
                if vals.len() > MAX_STRINGS {
                    v.push("…".into());
                }
                format!("{k}: {}", v.join("|"))
            })
            .collect();
        let (varying, constant): (Vec<_>, Vec<_>) =
            self.numbers().into_iter().partition(|(_, m)| m.max > m.min);
        for (k, m) in varying.iter().take(LINE_LEAVES) {
            // A mean far below the spread is rounding noise of a zero-mean signal.
            let scale = m.min.abs().max(m.max.abs());
            let mean = if m.mean.abs() < 1e-9 * scale { 0.0 } else { m.mean };
            parts.push(format!(
                "{k} {} ± {} [{}, {}]",
                g(mean),
                g(m.std()),
                g(m.min),
                g(m.max)
            ));
        }
        if varying.len() > LINE_LEAVES {
            parts.push(format!("+{} more varying", varying.len() - LINE_LEAVES));
        }
        if !constant.is_empty() {
            let shown: Vec<_> = constant
                .iter()
                .take(3)
                .map(|(k, m)| format!("{k} = {}", g(m.min)))
                .collect();
            let more = if constant.len() > 3 {
                format!(", +{} more", constant.len() - 3)
            } else {
                String::new()
            };
            parts.push(format!("constant: {}{more}", shown.join(", ")));
        }
        if self.cut_fields {
            parts.push(format!("(only the first {MAX_LEAVES} numeric fields summarised)"));
        }
        parts.join("; ")
    }
}

/// A number in 4 significant digits, without trailing noise.
fn g(x: f64) -> String {
    if x == 0.0 {
        return "0".into();
    }
    let a = x.abs();
    if (1e-3..1e5).contains(&a) {
        let decimals = (3 - a.log10().floor() as i32).max(0) as usize;
        let s = format!("{x:.decimals$}");
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        }
    } else {
        format!("{x:.3e}")
    }
}

/// One topic of the report.
#[derive(Debug, Clone, Serialize)]
pub struct TopicReport {
    /// The topic.
    pub topic: String,
    /// Name of the channel's schema; None when it has none.
    pub schema: Option<String>,
    /// Encoding of the channel's schema (`jsonschema`); None when it has none.
    pub schema_encoding: Option<String>,
    /// Encoding of the channel's messages (`json`).
    pub message_encoding: String,
    /// Number of messages read.
    pub count: u64,
    /// Messages per second over the topic's span \[Hz\]; None with fewer than two distinct log times.
    pub rate_hz: Option<f64>,
    /// Earliest log time of its messages \[s\].
    pub start_s: Option<f64>,
    /// Latest log time of its messages \[s\].
    pub end_s: Option<f64>,
    /// One line a person reads ([`TopicStats::summary_line`]); for messages not in JSON, their
    /// count and encoding.
    pub summary: String,
    /// Summaries of the numeric fields, in natural order (empty for messages not in JSON).
    pub fields: Vec<FieldSummary>,
    /// Messages that failed schema validation or JSON decoding.
    pub invalid: u64,
}

/// One attachment of the report.
#[derive(Debug, Clone, Serialize)]
pub struct AttachmentReport {
    /// The attachment's name.
    pub name: String,
    /// The attachment's media type.
    pub media_type: String,
    /// Size of its data \[bytes\].
    pub bytes: u64,
    /// Its log time \[s\].
    pub log_time_s: f64,
}

/// One metadata record of the report.
#[derive(Debug, Clone, Serialize)]
pub struct MetadataReport {
    /// The record's name (`seastate` for the tool's own).
    pub name: String,
    /// Its key-value pairs.
    pub entries: BTreeMap<String, String>,
}

/// Everything `inspect` says about one file.
#[derive(Debug, Clone, Serialize)]
pub struct FileReport {
    /// The file's path, as given.
    pub file: String,
    /// Size of the file \[bytes\].
    pub bytes: u64,
    /// Whether the file was read through its index (else front to back).
    pub indexed: bool,
    /// The library its header record names (`seastate VERSION`, ...); None when none was read.
    pub library: Option<String>,
    /// Number of messages read, all topics together.
    pub messages: u64,
    /// Earliest log time of any message \[s\].
    pub start_s: Option<f64>,
    /// Latest log time of any message \[s\].
    pub end_s: Option<f64>,
    /// The same in RFC 3339 (UTC), for scripts.
    pub start_time: Option<String>,
    /// `end_s` in RFC 3339 (UTC), for scripts.
    pub end_time: Option<String>,
    /// Chunk count, compressions and sizes (an indexed file).
    pub chunks: Option<ChunkFigures>,
    /// One report per topic, sorted by topic.
    pub topics: Vec<TopicReport>,
    /// The attachments, in the order the file lists them.
    pub attachments: Vec<AttachmentReport>,
    /// The metadata records, in file order.
    pub metadata: Vec<MetadataReport>,
    /// Notes that do not make the file unusable (read sequentially, no schema, ...).
    pub warnings: Vec<String>,
    /// Problems that do: messages not matching their schema, broken schemas.
    pub problems: Vec<String>,
}

impl FileReport {
    /// Whether the file has no problems (`inspect` exits 1 when a file has any).
    pub fn ok(&self) -> bool {
        self.problems.is_empty()
    }
}

/// How `inspect` prints times.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TimeFormat {
    /// RFC 3339 when the times are wall-clock (after 2000), else seconds.
    #[default]
    Auto,
    /// RFC 3339 in UTC, to the millisecond (as `mcap info`).
    Rfc3339,
    /// Seconds since the epoch of the log times.
    Seconds,
}

impl std::str::FromStr for TimeFormat {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "auto" => Ok(Self::Auto),
            "rfc3339" => Ok(Self::Rfc3339),
            "seconds" => Ok(Self::Seconds),
            other => Err(format!("{other:?}: use auto, rfc3339 or seconds")),
        }
    }
}

/// 2000-01-01T00:00:00Z: log times before it are offsets from a start (a simulation's 0), not
/// dates.
const WALL_CLOCK_FROM_S: f64 = 946_684_800.0;

/// Whether `format` prints the log time `t_s` as a date (else as seconds).
fn shows_date(t_s: f64, format: TimeFormat) -> bool {
    match format {
        TimeFormat::Auto => t_s >= WALL_CLOCK_FROM_S,
        TimeFormat::Rfc3339 => t_s >= 0.0,
        TimeFormat::Seconds => false,
    }
}

/// A log time [s since the Unix epoch] as `format` says.
pub fn format_time(t_s: f64, format: TimeFormat) -> String {
    if shows_date(t_s, format) {
        // To the millisecond shown, rounded (1500537777.28 is 1500537777.2799999 in binary).
        let t = std::time::UNIX_EPOCH + std::time::Duration::from_millis((t_s * 1e3).round() as u64);
        humantime::format_rfc3339_millis(t).to_string()
    } else {
        format!("{t_s:.3} s")
    }
}

fn ns_to_s(ns: u64) -> f64 {
    ns as f64 * 1e-9
}

struct TopicState {
    stats: TopicStats,
    validator: Option<Validator>,
    decode: bool,
    invalid: u64,
}

/// Reads every message of `rec` and builds its report; `validate` checks each JSON message
/// against the schema registered in the file.
pub fn inspect_recording(rec: &Recording, validate: bool) -> Result<FileReport, RecordingError> {
    let mut warnings = Vec::new();
    let mut problems = Vec::new();
    // How the file was read; damaged chunks are errors, below.
    if let Some(w) = rec.mode_note() {
        warnings.push(format!("{}: {w}", rec.path().display()));
    }
    let mut states: BTreeMap<u16, TopicState> = BTreeMap::new();
    for ch in rec.channels() {
        let json = ch.message_encoding == MESSAGE_ENCODING;
        let mut validator = None;
        match &ch.schema {
            None if json => warnings.push(format!("topic {}: JSON messages without a schema", ch.topic)),
            None => {}
            Some(s) => {
                if s.name.starts_with("seastate.") || s.name.starts_with("foxglove.") {
                    match schema::lookup(&s.name) {
                        None if s.name.starts_with("seastate.") => warnings.push(format!(
                            "topic {}: schema {} is not one of seastate's",
                            ch.topic, s.name
                        )),
                        Some(def) if def.data != s.data.as_slice() => warnings.push(format!(
                            "topic {}: schema {} differs from the one this version of seastate embeds",
                            ch.topic, s.name
                        )),
                        _ => {}
                    }
                }
                if validate && json && s.encoding == SCHEMA_ENCODING {
                    match Validator::compile(&s.name, &s.data) {
                        Ok(v) => validator = Some(v),
                        Err(e) => problems.push(format!("topic {}: {e}", ch.topic)),
                    }
                }
            }
        }
        states.insert(
            ch.id,
            TopicState {
                stats: TopicStats::default(),
                validator,
                decode: json,
                invalid: 0,
            },
        );
    }
    for m in rec.messages(&Selection::all())? {
        let m = m?;
        let Some(st) = states.get_mut(&m.channel.id) else {
            continue;
        };
        st.stats.count(m.log_time);
        if !st.decode {
            continue;
        }
        match serde_json::from_slice::<serde_json::Value>(&m.data) {
            Ok(value) => {
                if let Some(v) = &st.validator {
                    if let Err(e) = v.check_value(&value) {
                        st.invalid += 1;
                        if st.invalid == 1 {
                            problems.push(format!(
                                "topic {}, message {} (log time {} ns): {e}",
                                m.channel.topic,
                                st.stats.count - 1,
                                m.log_time
                            ));
                        }
                    }
                }
                st.stats.add_fields(&value);
            }
            Err(e) => {
                st.invalid += 1;
                if st.invalid == 1 {
                    problems.push(format!(
                        "topic {}, message {}: not valid JSON: {e}",
                        m.channel.topic,
                        st.stats.count - 1
                    ));
                }
            }
        }
    }
    // The stages read past a damaged chunk with a warning; inspect, the file's checker, calls
    // each one an error.
    let damaged = rec.damaged_chunks();
    let any_damaged = !damaged.is_empty();
    problems.extend(damaged.into_iter().map(|d| d.problem));
    let prefix = format!("{}: ", rec.path().display());
    for e in rec.check_crcs() {
        // A damaged chunk also breaks the data section's CRC: the chunk is the news.
        if any_damaged
            && matches!(
                e,
                RecordingError::Crc {
                    what: "data section",
                    ..
                }
            )
        {
            continue;
        }
        let text = e.to_string();
        problems.push(text.strip_prefix(&prefix).map_or(text.clone(), str::to_string));
    }
    let mut topics = Vec::new();
    for ch in rec.channels() {
        let st = &states[&ch.id];
        if st.invalid > 1 {
            problems.push(format!(
                "topic {}: {} messages in all fail their schema",
                ch.topic, st.invalid
            ));
        }
        let summary = if st.decode {
            st.stats.summary_line()
        } else {
            format!("{} messages: values not decoded", ch.message_encoding)
        };
        topics.push(TopicReport {
            topic: ch.topic.clone(),
            schema: ch.schema.as_ref().map(|s| s.name.clone()),
            schema_encoding: ch.schema.as_ref().map(|s| s.encoding.clone()),
            message_encoding: ch.message_encoding.clone(),
            count: st.stats.count,
            rate_hz: st.stats.rate_hz(),
            start_s: st.stats.first.map(ns_to_s),
            end_s: st.stats.last.map(ns_to_s),
            summary,
            fields: st.stats.fields(),
            invalid: st.invalid,
        });
    }
    topics.sort_by(|a, b| a.topic.cmp(&b.topic));
    let attachments = rec
        .attachment_infos()
        .iter()
        .map(|a| AttachmentReport {
            name: a.name.clone(),
            media_type: a.media_type.clone(),
            bytes: a.data_size,
            log_time_s: ns_to_s(a.log_time),
        })
        .collect();
    let metadata = rec
        .metadata()
        .iter()
        .map(|(name, entries)| MetadataReport {
            name: name.clone(),
            entries: entries.clone(),
        })
        .collect();
    let total: u64 = topics.iter().map(|t| t.count).sum();
    let start = topics.iter().filter_map(|t| t.start_s).reduce(f64::min);
    let end = topics.iter().filter_map(|t| t.end_s).reduce(f64::max);
    Ok(FileReport {
        file: rec.path().display().to_string(),
        bytes: rec.len(),
        indexed: matches!(rec.read_mode(), ReadMode::Indexed),
        library: rec.header().map(|(_, l)| l.to_string()),
        messages: total,
        start_s: start,
        end_s: end,
        start_time: start.map(|t| format_time(t, TimeFormat::Rfc3339)),
        end_time: end.map(|t| format_time(t, TimeFormat::Rfc3339)),
        chunks: rec.chunk_figures(),
        topics,
        attachments,
        metadata,
        warnings,
        problems,
    })
}

/// The report as a person reads it.
pub fn render_text(r: &FileReport, times: TimeFormat) -> String {
    let mut s = String::new();
    let library = r
        .library
        .as_deref()
        .map(|l| format!(", written by {l}"))
        .unwrap_or_default();
    let _ = writeln!(
        s,
        "{}: {} bytes, {}{library}",
        r.file,
        r.bytes,
        if r.indexed {
            "indexed"
        } else {
            "no index (read sequentially)"
        }
    );
    match (r.start_s, r.end_s) {
        (Some(a), Some(b)) => {
            let _ = writeln!(
                s,
                "  {} messages, {} to {} ({:.3} s)",
                r.messages,
                format_time(a, times),
                format_time(b, times),
                b - a
            );
        }
        _ => {
            let _ = writeln!(s, "  {} messages", r.messages);
        }
    }
    if let Some(c) = &r.chunks {
        let names: Vec<&str> = c
            .compression
            .iter()
            .map(|n| if n.is_empty() { "none" } else { n.as_str() })
            .collect();
        let ratio = if c.compressed_bytes > 0 {
            format!(
                ", ratio {:.2}",
                c.uncompressed_bytes as f64 / c.compressed_bytes as f64
            )
        } else {
            String::new()
        };
        let _ = writeln!(
            s,
            "  {} chunks ({}): {} bytes compressed, {} uncompressed{ratio}",
            c.count,
            if names.is_empty() {
                "none".to_string()
            } else {
                names.join(", ")
            },
            c.compressed_bytes,
            c.uncompressed_bytes
        );
    }
    // Topic spans: seconds from the file's start when its times are dates, else as they are.
    let origin = r.start_s.filter(|&a| shows_date(a, times));
    let width = r.topics.iter().map(|t| t.topic.len()).max().unwrap_or(5).max(5);
    let swidth = r
        .topics
        .iter()
        .filter_map(|t| t.schema.as_ref().map(String::len))
        .max()
        .unwrap_or(6)
        .max(6);
    let _ = writeln!(
        s,
        "  {:width$}  {:swidth$}  {:>8}  {:>9}  {:>17}",
        "topic",
        "schema",
        "count",
        "rate [Hz]",
        if origin.is_some() {
            "span [s from start]"
        } else {
            "span [s]"
        }
    );
    for t in &r.topics {
        let rate = t.rate_hz.map_or("-".into(), |x| format!("{x:.2}"));
        let o = origin.unwrap_or(0.0);
        let span = match (t.start_s, t.end_s) {
            (Some(a), Some(b)) => format!("{:.3} - {:.3}", a - o, b - o),
            _ => "-".into(),
        };
        let schema = t.schema.as_deref().unwrap_or("(none)");
        let _ = writeln!(
            s,
            "  {:width$}  {schema:swidth$}  {:>8}  {rate:>9}  {span:>17}",
            t.topic, t.count
        );
        if !t.summary.is_empty() {
            let _ = writeln!(s, "      {}", t.summary);
        }
    }
    if !r.attachments.is_empty() {
        let _ = writeln!(s, "  attachments:");
        for a in &r.attachments {
            let _ = writeln!(
                s,
                "    {} ({}, {} bytes, at {:.3} s)",
                a.name, a.media_type, a.bytes, a.log_time_s
            );
        }
    }
    if !r.metadata.is_empty() {
        let _ = writeln!(s, "  metadata:");
        for m in &r.metadata {
            let entries: Vec<_> = m.entries.iter().map(|(k, v)| format!("{k}={v}")).collect();
            let _ = writeln!(s, "    {}: {}", m.name, entries.join(", "));
        }
    }
    for w in &r.warnings {
        let _ = writeln!(s, "  warning: {w}");
    }
    for p in &r.problems {
        let _ = writeln!(s, "  problem: {p}");
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moments_match_the_textbook_formulas() {
        let xs = [1.0, 2.0, 4.0, 7.0];
        let mut m = Moments::default();
        xs.iter().for_each(|&x| m.push(x));
        let mean = xs.iter().sum::<f64>() / 4.0;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / 4.0;
        assert!((m.mean - mean).abs() < 1e-12);
        assert!((m.std() - var.sqrt()).abs() < 1e-12);
        assert_eq!((m.min, m.max), (1.0, 7.0));
    }

    #[test]
    fn rate_counts_intervals_not_samples() {
        let mut t = TopicStats::default();
        for i in 0..101u64 {
            t.count(i * 10_000_000);
        }
        assert!((t.rate_hz().unwrap() - 100.0).abs() < 1e-9);
    }

    #[test]
    fn indexed_fields_sort_as_numbers() {
        let mut names = ["p[10]", "p[1]", "p[0]", "p[11]", "p[2]", "a9", "a10", "b"];
        names.sort_by(|a, b| natural_cmp(a, b));
        assert_eq!(
            names,
            ["a9", "a10", "b", "p[0]", "p[1]", "p[2]", "p[10]", "p[11]"]
        );
        assert_eq!(natural_cmp("x007", "x7"), std::cmp::Ordering::Equal);
        let mut t = TopicStats::default();
        let v = serde_json::json!({"p": (0..12).collect::<Vec<_>>()});
        t.add_fields(&v);
        let names: Vec<_> = t.fields().into_iter().map(|f| f.field).collect();
        assert_eq!(names[..3], ["p[0]", "p[1]", "p[2]"]);
        assert_eq!(names[10..], ["p[10]", "p[11]"]);
    }

    #[test]
    fn times_print_as_rfc_3339_when_they_are_wall_clock() {
        let t = 1_500_537_777.28;
        assert_eq!(format_time(t, TimeFormat::Rfc3339), "2017-07-20T08:02:57.280Z");
        assert_eq!(format_time(t, TimeFormat::Auto), "2017-07-20T08:02:57.280Z");
        assert_eq!(format_time(12.5, TimeFormat::Auto), "12.500 s");
        assert_eq!(format_time(t, TimeFormat::Seconds), "1500537777.280 s");
    }

    #[test]
    fn leaves_skip_times_and_index_arrays() {
        let mut t = TopicStats::default();
        let v: serde_json::Value = serde_json::from_str(
            r#"{"timestamp":{"sec":1,"nsec":2},"eta":[1,2],"frame_id":"imu1","a":{"z":-9.81}}"#,
        )
        .unwrap();
        t.add_fields(&v);
        let names: Vec<_> = t.fields().into_iter().map(|f| f.field).collect();
        assert_eq!(names, ["a.z", "eta[0]", "eta[1]"]);
        assert_eq!(
            t.summary_line(),
            "frame_id: imu1; constant: a.z = -9.81, eta[0] = 1, eta[1] = 2"
        );
        let v2: serde_json::Value =
            serde_json::from_str(r#"{"eta":[3,2],"frame_id":"imu2","a":{"z":-9.81}}"#).unwrap();
        t.add_fields(&v2);
        assert_eq!(
            t.summary_line(),
            "frame_id: imu1|imu2; eta[0] 2 ± 1 [1, 3]; constant: a.z = -9.81, eta[1] = 2"
        );
    }

    #[test]
    fn numbers_print_with_four_significant_digits() {
        assert_eq!(g(9.80665), "9.807");
        assert_eq!(g(-0.012345), "-0.01235");
        assert_eq!(g(100.0), "100");
        assert_eq!(g(1.5e-7), "1.500e-7");
    }
}
