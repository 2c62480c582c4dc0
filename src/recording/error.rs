//! Errors of the MCAP layer. Every variant names the file and, where it helps, the byte,
//! topic or message, so the CLI can print it as one line.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    #[error("{}: cannot open: {source}", path.display())]
    Open { path: PathBuf, source: std::io::Error },
    #[error("{}: cannot read at byte {offset}: {source}", path.display())]
    Read {
        path: PathBuf,
        offset: u64,
        source: std::io::Error,
    },
    #[error("{}: empty file (0 bytes), not an MCAP recording", path.display())]
    Empty { path: PathBuf },
    #[error("{}: not an MCAP file (it does not start with the MCAP magic bytes)", path.display())]
    NotMcap { path: PathBuf },
    #[error(
        "{}: {what} at byte {offset}: CRC mismatch (stored {saved:08x}, computed {calculated:08x}); the file is corrupt",
        path.display()
    )]
    Crc {
        path: PathBuf,
        what: &'static str,
        offset: u64,
        saved: u32,
        calculated: u32,
    },
    #[error("{}: corrupt record at byte {offset}: {detail}", path.display())]
    Corrupt {
        path: PathBuf,
        offset: u64,
        detail: String,
    },
    #[error("{}: no topic {topic}; the file has: {}", path.display(), if available.is_empty() { "no topics".to_string() } else { available.join(", ") })]
    MissingTopic {
        path: PathBuf,
        topic: String,
        available: Vec<String>,
    },
    #[error("{}: channel {topic} (id {channel_id}) refers to schema id {schema_id}, which the file does not define", path.display())]
    UnknownSchema {
        path: PathBuf,
        topic: String,
        channel_id: u16,
        schema_id: u16,
    },
    #[error("{}: topic {topic} has {found}, expected schema {expected}", path.display())]
    WrongSchema {
        path: PathBuf,
        topic: String,
        found: String,
        expected: String,
    },
    #[error("{}: topic {topic}, message {index} (log time {log_time} ns): {detail}", path.display())]
    BadMessage {
        path: PathBuf,
        topic: String,
        index: u64,
        log_time: u64,
        detail: String,
    },
    /// Creating, writing or renaming the output file ([`crate::output`]).
    #[error(transparent)]
    Output(#[from] crate::output::OutputError),
    #[error("{}: MCAP writer: {source}", path.display())]
    Mcap { path: PathBuf, source: mcap::McapError },
    #[error("{}: {detail}", path.display())]
    Invalid { path: PathBuf, detail: String },
    /// An error reading a recording with damaged chunks, which may be why.
    #[error("{source} (the input is damaged: {damage})")]
    Damaged {
        source: Box<RecordingError>,
        damage: String,
    },
}

pub type Result<T, E = RecordingError> = std::result::Result<T, E>;

impl RecordingError {
    /// Maps an error of the `mcap` crate met while decoding the record at `offset`.
    pub(crate) fn from_mcap(path: &std::path::Path, offset: u64, e: mcap::McapError) -> Self {
        use mcap::McapError as M;
        let path = path.to_path_buf();
        match e {
            M::BadChunkCrc { saved, calculated } => Self::Crc {
                path,
                what: "chunk",
                offset,
                saved,
                calculated,
            },
            M::BadAttachmentCrc { saved, calculated } => Self::Crc {
                path,
                what: "attachment",
                offset,
                saved,
                calculated,
            },
            M::BadDataCrc { saved, calculated } => Self::Crc {
                path,
                what: "data section",
                offset,
                saved,
                calculated,
            },
            M::BadSummaryCrc { saved, calculated } => Self::Crc {
                path,
                what: "summary section",
                offset,
                saved,
                calculated,
            },
            M::UnsupportedCompression(c) => Self::Corrupt {
                path,
                offset,
                detail: format!("chunk compression `{c}` is not supported (zstd, lz4 or none)"),
            },
            other => Self::Corrupt {
                path,
                offset,
                detail: other.to_string(),
            },
        }
    }
}
