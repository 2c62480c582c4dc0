//! Pass-through: an input copied into an output with every schema, channel, message (same
//! bytes, sequence, log and publish time), metadata record and attachment.

use std::collections::HashMap;

use super::error::Result;
use super::reader::{RawMessage, Recording, Selection};
use super::writer::RecordingWriter;

/// What a pass-through copied.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct CopyReport {
    /// Schema records copied: all of the input's, also those no channel uses.
    pub schemas: usize,
    /// Channels declared in the output (those of skipped topics are not).
    pub channels: usize,
    /// Messages copied (those of skipped topics are not).
    pub messages: u64,
    /// Attachments copied.
    pub attachments: usize,
    /// Metadata records copied (the writer adds its own when it finishes).
    pub metadata: usize,
}

/// Copies everything in `input` into `output`, except the messages of `skip_topics` (a stage
/// that rewrites a topic passes it here and writes its own). Channels of skipped topics are
/// not declared either, so the stage can declare them afresh.
pub fn copy_recording(
    input: &Recording,
    output: &mut RecordingWriter,
    skip_topics: &[&str],
) -> Result<CopyReport> {
    copy_recording_with(input, output, skip_topics, |_, _| Ok(()))
}

/// As [`copy_recording`], calling `before` ahead of each copied message (skipped topics too)
/// and once more at the end with `None`, so a stage can interleave its own messages in time
/// order: `before` writes whatever it has up to the message's log time.
pub fn copy_recording_with(
    input: &Recording,
    output: &mut RecordingWriter,
    skip_topics: &[&str],
    mut before: impl FnMut(&mut RecordingWriter, Option<&RawMessage>) -> Result<()>,
) -> Result<CopyReport> {
    let mut report = CopyReport::default();
    for s in input.schemas() {
        output.raw_schema(&s.name, &s.encoding, &s.data)?;
        report.schemas += 1;
    }
    let mut handles = HashMap::new();
    for ch in input.channels() {
        if skip_topics.contains(&ch.topic.as_str()) {
            continue;
        }
        let schema = ch
            .schema
            .as_ref()
            .map(|s| (s.name.as_str(), s.encoding.as_str(), s.data.as_slice()));
        let h = output.raw_channel(&ch.topic, &ch.message_encoding, &ch.metadata, schema)?;
        handles.insert(ch.id, h);
        report.channels += 1;
    }
    for info in input.attachment_infos() {
        let data = input.attachment_data(info)?;
        output.attach(
            &info.name,
            &info.media_type,
            info.log_time,
            info.create_time,
            &data,
        )?;
        report.attachments += 1;
    }
    for (name, map) in input.metadata() {
        // Earlier stages' records come first; the writer adds this stage's own record when it
        // finishes, so the `seastate` records read as the file's history in order.
        output.write_metadata(name, map)?;
        report.metadata += 1;
    }
    // Attachments and metadata describe the recording: they go first, so a copy cut short
    // keeps them.
    for m in input.messages(&Selection::all())? {
        let m = m?;
        before(output, Some(&m))?;
        if let Some(&h) = handles.get(&m.channel.id) {
            output.write_raw(h, m.sequence, m.log_time, m.publish_time, &m.data)?;
            report.messages += 1;
        }
    }
    before(output, None)?;
    Ok(report)
}
