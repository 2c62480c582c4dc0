//! The one MCAP layer every stage uses: no stage touches raw records.
//!
//! - [`Recording`] reads a file: messages of chosen topics and a time range through the index
//!   when the file has one, sequentially otherwise; a truncated or unindexed file still yields
//!   every message of its complete chunks, and [`Recording::read_mode`] says how many and where
//!   the scan stopped.
//! - [`RecordingWriter`] writes one: zstd chunks, summary with chunk and message indexes and
//!   statistics, a `seastate` metadata record (tool version, command line), JSON attachments;
//!   written to a temporary file beside the target and renamed on success.
//! - [`copy_recording`] passes an input through into an output unchanged.

mod chunk;
mod copy;
mod error;
mod reader;
mod writer;

pub use copy::{copy_recording, copy_recording_with, CopyReport};
pub use error::{RecordingError, Result};
pub use reader::{
    AttachmentInfo, ChannelInfo, ChunkFigures, DamagedChunk, Messages, RawMessage, ReadMode, Recording,
    SchemaInfo, Selection, Stamped,
};
pub use writer::{ChannelHandle, RecordingWriter, WriterOptions, TOOL_METADATA_NAME};

/// Media type of the JSON attachments the project writes.
pub const JSON_MEDIA_TYPE: &str = "application/json";
