//! Errors of the MCAP layer. Every variant names the file and, where it helps, the byte,
//! topic or message, so the CLI can print it as one line.

use std::path::PathBuf;

/// An error reading or writing a recording.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    /// The file cannot be opened, or its size read (missing, no permission).
    #[error("{}: cannot open: {source}", path.display())]
    Open {
        /// The file.
        path: PathBuf,
        /// The error of the operating system.
        source: std::io::Error,
    },
    /// The path is a folder, where a recording was expected.
    #[error("{}: is a folder, not a recording", path.display())]
    Folder {
        /// The folder.
        path: PathBuf,
    },
    /// Seeking to or reading from a position of an open file failed.
    #[error("{}: cannot read at byte {offset}: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// Where the read began [bytes from the start of the file].
        offset: u64,
        /// The error of the operating system.
        source: std::io::Error,
    },
    /// The file is 0 bytes long.
    #[error("{}: empty file (0 bytes), not an MCAP recording", path.display())]
    Empty {
        /// The file.
        path: PathBuf,
    },
    /// The file does not start with the MCAP magic (or, shorter than it, with its first bytes).
    #[error("{}: not an MCAP file (it does not start with the MCAP magic bytes)", path.display())]
    NotMcap {
        /// The file.
        path: PathBuf,
    },
    #[error(
        "{}: {what} at byte {offset}: CRC mismatch (stored {saved:08x}, computed {calculated:08x}); the file is corrupt",
        path.display()
    )]
    /// A CRC stored in the file differs from the one computed over the bytes it covers: of a
    /// chunk's uncompressed data, an attachment, the data section or the summary section.
    Crc {
        /// The file.
        path: PathBuf,
        /// What the CRC covers: `"chunk"`, `"attachment"`, `"data section"` or `"summary section"`.
        what: &'static str,
        /// Where the chunk, attachment or summary section starts (0 for the data section)
        /// [bytes from the start of the file].
        offset: u64,
        /// The CRC-32 stored in the file.
        saved: u32,
        /// The CRC-32 of the bytes as read.
        calculated: u32,
    },
    #[error("{}: corrupt record at byte {offset}: {detail}", path.display())]
    /// A record that cannot be read as it stands: it runs past the end of its file, chunk or
    /// record, a chunk's sizes do not fit its data or its data does not decompress, a message
    /// names a channel no record defines, or an index points at the wrong record.
    Corrupt {
        /// The file.
        path: PathBuf,
        /// Where the top-level record starts (for a record inside a chunk, the chunk)
        /// [bytes from the start of the file].
        offset: u64,
        /// What is wrong, for a person.
        detail: String,
    },
    #[error("{}: no topic {topic}; the file has: {}", path.display(), if available.is_empty() { "no topics".to_string() } else { available.join(", ") })]
    /// A [`Selection`](super::Selection) names a topic that no channel of the file has.
    MissingTopic {
        /// The file.
        path: PathBuf,
        /// The topic asked for.
        topic: String,
        /// The topics the file has, sorted.
        available: Vec<String>,
    },
    #[error("{}: channel {topic} (id {channel_id}) refers to schema id {schema_id}, which the file does not define", path.display())]
    /// A channel record refers to a schema id that no schema record before it defines.
    UnknownSchema {
        /// The file.
        path: PathBuf,
        /// The channel's topic.
        topic: String,
        /// The channel's id in the file.
        channel_id: u16,
        /// The schema id the channel refers to.
        schema_id: u16,
    },
    #[error("{}: topic {topic} has {found}, expected schema {expected}", path.display())]
    /// A topic read as a typed message carries another schema, or none
    /// ([`Recording::expect_schema`](super::Recording::expect_schema)).
    WrongSchema {
        /// The file.
        path: PathBuf,
        /// The topic read.
        topic: String,
        /// What the topic carries: `schema NAME` or `no schema`.
        found: String,
        /// The name of the schema the reader needs (`seastate.Imu`, ...).
        expected: String,
    },
    #[error("{}: topic {topic}, message {index} (log time {log_time} ns): {detail}", path.display())]
    /// A message does not decode as the type its topic is read as
    /// ([`Recording::decode`](super::Recording::decode)).
    BadMessage {
        /// The file.
        path: PathBuf,
        /// The message's topic.
        topic: String,
        /// Number of the message among those of its topic that were read, from 0.
        index: u64,
        /// The message's log time \[ns\].
        log_time: u64,
        /// The decoding error, naming the schema and the field.
        detail: String,
    },
    /// Creating, writing or renaming the output file ([`crate::output`]).
    #[error(transparent)]
    Output(#[from] crate::output::OutputError),
    /// An error of the `mcap` crate's writer other than I/O (that one is reported as
    /// [`Output`](Self::Output)).
    #[error("{}: MCAP writer: {source}", path.display())]
    Mcap {
        /// The file being written, by its target path.
        path: PathBuf,
        /// The writer's error.
        source: mcap::McapError,
    },
    /// Something refused though nothing is damaged: when reading, a chunk compression other
    /// than zstd, lz4 or none, or a JSON attachment that does not parse; when writing, a schema
    /// that is not embedded, or a message or attachment that does not encode or fails its schema.
    #[error("{}: {detail}", path.display())]
    Invalid {
        /// The file read, or the target of the file written.
        path: PathBuf,
        /// What is wrong, for a person.
        detail: String,
    },
    /// An error reading a recording with damaged chunks, which may be why.
    #[error("{source} (the input is damaged: {damage})")]
    Damaged {
        /// The error itself.
        source: Box<RecordingError>,
        /// The damaged chunks skipped ([`Recording::damage_note`](super::Recording::damage_note)).
        damage: String,
    },
}

/// A result of the MCAP layer, with [`RecordingError`] by default.
pub type Result<T, E = RecordingError> = std::result::Result<T, E>;

impl RecordingError {
    /// Whether this is a write that every later output to the same disk would fail too
    /// ([`OutputError::exhausts_storage`](crate::output::OutputError::exhausts_storage)).
    pub fn exhausts_storage(&self) -> bool {
        match self {
            Self::Output(e) => e.exhausts_storage(),
            Self::Damaged { source, .. } => source.exhausts_storage(),
            _ => false,
        }
    }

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
