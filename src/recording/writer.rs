//! Writing recordings atomically: a temporary file beside the target, renamed on success.

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use mcap::records::MessageHeader;
use serde::Serialize;

use super::error::{RecordingError, Result};
use super::JSON_MEDIA_TYPE;
use crate::messages::MessageType;
use crate::output::{OutputError, OutputFile};
use crate::schema::{self, MESSAGE_ENCODING, SCHEMA_ENCODING};

/// Name of the metadata record every stage writes (tool version, command line, stage).
pub const TOOL_METADATA_NAME: &str = "seastate";

/// How a recording is written.
#[derive(Debug, Clone)]
pub struct WriterOptions {
    /// Replace an existing file at the target path.
    pub force: bool,
    /// The stage writing the file (`simulate`, `fuse`, ...), recorded in the metadata.
    pub stage: String,
    /// The command line that produced the file, recorded in the metadata.
    pub command_line: Vec<String>,
    /// Target uncompressed chunk size in bytes.
    pub chunk_size: u64,
    /// Flush the file to disk before renaming it into place (on by default). A campaign of
    /// thousands of files turns it off per file and flushes its manifest instead: the rename is
    /// still atomic for every reader; only a power cut can leave a case file short, and the
    /// reader then reports it as truncated.
    pub sync: bool,
    /// zstd level (0 for zstd's default, 3; 1–22).
    pub compression_level: u32,
    /// Check every typed message against its embedded schema before writing it.
    /// On by default in debug builds (so every test checks what it writes), off in release.
    pub validate: bool,
}

impl Default for WriterOptions {
    fn default() -> Self {
        Self {
            force: false,
            stage: String::new(),
            command_line: std::env::args().collect(),
            chunk_size: 1 << 20,
            sync: true,
            compression_level: 0,
            validate: cfg!(debug_assertions),
        }
    }
}

impl WriterOptions {
    /// The default options, for the stage named `stage` (`simulate`, `fuse`, ...).
    pub fn stage(stage: &str) -> Self {
        Self {
            stage: stage.to_string(),
            ..Self::default()
        }
    }
    /// These options, replacing an existing file at the target when `force` is true.
    pub fn force(mut self, force: bool) -> Self {
        self.force = force;
        self
    }
}

/// A channel registered with the writer; pass it to [`RecordingWriter::write`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ChannelHandle {
    id: u16,
    schema: Option<&'static str>,
}

/// Writes one MCAP recording. Nothing appears at the target path until [`finish`] succeeds;
/// dropping the writer earlier (an error, a panic) removes the temporary file.
///
/// [`finish`]: RecordingWriter::finish
pub struct RecordingWriter {
    target: PathBuf,
    inner: Option<mcap::Writer<BufWriter<OutputFile>>>,
    /// Next sequence number of each channel, by channel id (ids are small and dense).
    sequences: Vec<u32>,
    /// The encoding of the message being written, kept to reuse its allocation.
    scratch: Vec<u8>,
    validate: bool,
    tool_metadata: BTreeMap<String, String>,
}

impl std::fmt::Debug for RecordingWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RecordingWriter")
            .field("target", &self.target)
            .finish_non_exhaustive()
    }
}

/// Shell-like quoting of a command line, for the metadata record.
fn quote_command(args: &[String]) -> String {
    args.iter()
        .map(|a| {
            if !a.is_empty()
                && a.chars()
                    .all(|c| c.is_ascii_alphanumeric() || "-_./=:,+@%".contains(c))
            {
                a.clone()
            } else {
                format!("'{}'", a.replace('\'', r"'\''"))
            }
        })
        .collect::<Vec<_>>()
        .join(" ")
}

impl RecordingWriter {
    /// Creates the temporary file beside `path` ([`OutputFile`]) and writes the header.
    pub fn create(path: impl AsRef<Path>, options: &WriterOptions) -> Result<Self> {
        let target = path.as_ref().to_path_buf();
        let file = OutputFile::create(&target, options.force)?.sync(options.sync);
        let inner = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .profile("")
            .library(format!("seastate {}", env!("CARGO_PKG_VERSION")))
            .chunk_size(Some(options.chunk_size))
            // Stages run many files in parallel, one per core: keep each compressor on its thread.
            .compression_threads(0)
            .compression_level(options.compression_level)
            .create(BufWriter::with_capacity(1 << 16, file));
        let mut tool_metadata = BTreeMap::new();
        tool_metadata.insert("version".to_string(), env!("CARGO_PKG_VERSION").to_string());
        tool_metadata.insert("command".to_string(), quote_command(&options.command_line));
        if !options.stage.is_empty() {
            tool_metadata.insert("stage".to_string(), options.stage.clone());
        }
        let mut writer = Self {
            target: target.clone(),
            inner: None,
            sequences: Vec::new(),
            scratch: Vec::new(),
            validate: options.validate,
            tool_metadata,
        };
        writer.inner = Some(inner.map_err(|e| mcap_error(&target, e))?);
        Ok(writer)
    }

    /// The path the file will have once finished.
    pub fn target(&self) -> &Path {
        &self.target
    }

    fn mcap(&mut self) -> &mut mcap::Writer<BufWriter<OutputFile>> {
        self.inner.as_mut().expect("writer used after finish")
    }

    fn mcap_err(&self, source: mcap::McapError) -> RecordingError {
        mcap_error(&self.target, source)
    }

    /// Registers `topic` with the embedded schema of `T`.
    pub fn channel<T: MessageType>(&mut self, topic: &str) -> Result<ChannelHandle> {
        let def = schema::lookup(T::SCHEMA).ok_or_else(|| RecordingError::Invalid {
            path: self.target.clone(),
            detail: format!("schema {} is not embedded", T::SCHEMA),
        })?;
        let schema_id = self
            .mcap()
            .add_schema(def.name, SCHEMA_ENCODING, def.data)
            .map_err(|e| self.mcap_err(e))?;
        let id = self
            .mcap()
            .add_channel(schema_id, topic, MESSAGE_ENCODING, &BTreeMap::new())
            .map_err(|e| self.mcap_err(e))?;
        Ok(ChannelHandle {
            id,
            schema: Some(def.name),
        })
    }

    /// Registers a channel exactly as another file declares it (for pass-through).
    pub fn raw_channel(
        &mut self,
        topic: &str,
        message_encoding: &str,
        metadata: &BTreeMap<String, String>,
        schema: Option<(&str, &str, &[u8])>,
    ) -> Result<ChannelHandle> {
        let schema_id = match schema {
            Some((name, encoding, data)) => self
                .mcap()
                .add_schema(name, encoding, data)
                .map_err(|e| self.mcap_err(e))?,
            None => 0,
        };
        let id = self
            .mcap()
            .add_channel(schema_id, topic, message_encoding, metadata)
            .map_err(|e| self.mcap_err(e))?;
        Ok(ChannelHandle { id, schema: None })
    }

    /// Registers a schema that no channel uses (pass-through keeps those too).
    pub fn raw_schema(&mut self, name: &str, encoding: &str, data: &[u8]) -> Result<u16> {
        self.mcap()
            .add_schema(name, encoding, data)
            .map_err(|e| self.mcap_err(e))
    }

    /// Writes a typed message at `log_time` (also its publish time).
    pub fn write<T: MessageType>(
        &mut self,
        channel: ChannelHandle,
        log_time: u64,
        message: &T,
    ) -> Result<()> {
        let mut data = std::mem::take(&mut self.scratch);
        data.clear();
        message
            .write_json(&mut data)
            .map_err(|e| RecordingError::Invalid {
                path: self.target.clone(),
                detail: format!("cannot encode a {} message: {e}", T::SCHEMA),
            })?;
        let written = self.write_encoded(channel, log_time, &data);
        self.scratch = data;
        written
    }

    /// Validates (when asked) and writes one encoded message with the channel's next sequence.
    fn write_encoded(&mut self, channel: ChannelHandle, log_time: u64, data: &[u8]) -> Result<()> {
        if self.validate {
            if let Some(v) = channel.schema.and_then(schema::embedded_validator) {
                let value = serde_json::from_slice(data).expect("just encoded");
                v.check_value(&value).map_err(|e| RecordingError::Invalid {
                    path: self.target.clone(),
                    detail: e.to_string(),
                })?;
            }
        }
        let slot = usize::from(channel.id);
        if slot >= self.sequences.len() {
            self.sequences.resize(slot + 1, 0);
        }
        let sequence = self.sequences[slot];
        self.sequences[slot] = sequence.wrapping_add(1);
        self.write_raw(channel, sequence, log_time, log_time, data)
    }

    /// Writes message bytes as they are.
    pub fn write_raw(
        &mut self,
        channel: ChannelHandle,
        sequence: u32,
        log_time: u64,
        publish_time: u64,
        data: &[u8],
    ) -> Result<()> {
        let header = MessageHeader {
            channel_id: channel.id,
            sequence,
            log_time,
            publish_time,
        };
        self.mcap()
            .write_to_known_channel(&header, data)
            .map_err(|e| self.mcap_err(e))
    }

    /// Adds a JSON attachment (configuration that describes the recording).
    pub fn attach_json<T: Serialize + ?Sized>(&mut self, name: &str, log_time: u64, value: &T) -> Result<()> {
        let data = serde_json::to_vec_pretty(value).map_err(|e| RecordingError::Invalid {
            path: self.target.clone(),
            detail: format!("cannot encode attachment {name}: {e}"),
        })?;
        self.attach(name, JSON_MEDIA_TYPE, log_time, log_time, &data)
    }

    /// Adds an attachment as it is.
    pub fn attach(
        &mut self,
        name: &str,
        media_type: &str,
        log_time: u64,
        create_time: u64,
        data: &[u8],
    ) -> Result<()> {
        let att = mcap::Attachment {
            log_time,
            create_time,
            name: name.to_string(),
            media_type: media_type.to_string(),
            data: Cow::Borrowed(data),
        };
        self.mcap().attach(&att).map_err(|e| self.mcap_err(e))
    }

    /// Writes the tool's record for another stage that ran within this command (fusion
    /// inside `annotate --fuse`), as that stage's own output would have carried it.
    pub fn record_stage(&mut self, stage: &str) -> Result<()> {
        let mut meta = self.tool_metadata.clone();
        meta.insert("stage".to_string(), stage.to_string());
        self.write_metadata(TOOL_METADATA_NAME, &meta)
    }

    /// Adds a metadata record.
    pub fn write_metadata(&mut self, name: &str, metadata: &BTreeMap<String, String>) -> Result<()> {
        let m = mcap::records::Metadata {
            name: name.to_string(),
            metadata: metadata.clone(),
        };
        self.mcap().write_metadata(&m).map_err(|e| self.mcap_err(e))
    }

    /// Writes the tool metadata and the summary, flushes, syncs and renames the file into place.
    pub fn finish(mut self) -> Result<PathBuf> {
        let meta = std::mem::take(&mut self.tool_metadata);
        self.write_metadata(TOOL_METADATA_NAME, &meta)?;
        let mut inner = self.inner.take().expect("finish called once");
        inner.finish().map_err(|e| self.mcap_err(e))?;
        let buf = inner.into_inner();
        let file = buf
            .into_inner()
            .map_err(|e| OutputError::write(&self.target, e.into_error()))?;
        Ok(file.finish()?)
    }
}

/// An error of the `mcap` writer; an I/O error underneath (a full disk) is reported as the
/// write error it is.
fn mcap_error(path: &Path, source: mcap::McapError) -> RecordingError {
    match source {
        mcap::McapError::Io(e) => OutputError::write(path, e).into(),
        source => RecordingError::Mcap {
            path: path.to_path_buf(),
            source,
        },
    }
}

impl Drop for RecordingWriter {
    fn drop(&mut self) {
        // Not finished: the output is incomplete. The mcap writer's own drop would write a
        // summary; the file is removed with the `OutputFile` it holds either way.
        if let Some(inner) = self.inner.take() {
            drop(inner);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn command_lines_are_quoted_for_a_shell() {
        let args: Vec<String> = ["seastate", "inspect", "a b.mcap", "it's"]
            .map(String::from)
            .into();
        assert_eq!(quote_command(&args), r#"seastate inspect 'a b.mcap' 'it'\''s'"#);
    }

    /// A file that holds `room` bytes, then fails as a full disk does (ENOSPC).
    struct SmallDisk {
        file: std::io::Cursor<Vec<u8>>,
        room: usize,
    }

    impl std::io::Write for SmallDisk {
        fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
            let free = self.room.saturating_sub(self.file.position() as usize);
            if free == 0 {
                return Err(std::io::Error::from_raw_os_error(libc::ENOSPC));
            }
            self.file.write(&buf[..buf.len().min(free)])
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    impl std::io::Seek for SmallDisk {
        fn seek(&mut self, pos: std::io::SeekFrom) -> std::io::Result<u64> {
            self.file.seek(pos)
        }
    }

    /// However deep in the `mcap` writer a full disk is met (a message header, a chunk, the
    /// summary), it comes out as the full disk that stops a batch.
    #[test]
    fn a_full_disk_anywhere_in_the_mcap_writer_is_a_full_disk() {
        for (room, chunk) in [
            (0, None),
            (40, None),
            (3000, None),
            (3000, Some(512)),
            (20_000, Some(4096)),
        ] {
            let disk = SmallDisk {
                file: Default::default(),
                room,
            };
            let sink = std::io::BufWriter::with_capacity(16, disk);
            let mut w = match mcap::WriteOptions::new()
                .chunk_size(chunk)
                .use_chunks(chunk.is_some())
                .compression(None)
                .create(sink)
            {
                Ok(w) => w,
                Err(e) => {
                    assert!(mcap_error(Path::new("o"), e).exhausts_storage(), "{room}");
                    continue;
                }
            };
            let failed = (|| {
                let schema = w.add_schema("s", "jsonschema", b"{}")?;
                let channel = w.add_channel(schema, "/t", "json", &BTreeMap::new())?;
                for k in 0..1000u64 {
                    let header = mcap::records::MessageHeader {
                        channel_id: channel,
                        sequence: k as u32,
                        log_time: k,
                        publish_time: k,
                    };
                    w.write_to_known_channel(&header, b"{\"x\": 0.123456789}")?;
                }
                w.finish()
            })()
            .expect_err("the sink fills up");
            let e = mcap_error(Path::new("o"), failed);
            assert!(e.exhausts_storage(), "room {room}, chunk {chunk:?}: {e}");
            assert!(e.to_string().contains("the disk is full"), "{e}");
        }
    }
}
