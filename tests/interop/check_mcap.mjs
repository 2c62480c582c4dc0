#!/usr/bin/env node
// Read MCAP files with Foxglove's TypeScript MCAP library (@mcap/core) and
// count what they hold.
//
// usage: node check_mcap.mjs [--json] FILE...
//
// Each file is opened with McapIndexedReader (random access through its
// summary). A file without a summary, or whose summary has no chunk indexes,
// cannot be read that way and is read front to back with McapStreamReader
// instead ("indexed": false in the output). Messages on "json" channels must
// be UTF-8 JSON; attachments with media type application/json must parse;
// the Statistics record (if any) must agree with what was read. Messages are
// not validated against their schemas here (check_mcap.py does that).
//
// With --json prints one JSON object per file:
//   {"file", "ok", "indexed", "messages", "per_topic", "attachments",
//    "metadata", "errors" (first 20), "error_count"}
// otherwise one readable line per file (plus its errors). Exit status 0 only
// if every file is ok.

import { open, readFile } from "node:fs/promises";
import { McapIndexedReader, McapStreamReader } from "@mcap/core";
import { decompress as zstdDecompress } from "fzstd";

const MAX_ERRORS = 20;
const MCAP_MAGIC = Uint8Array.from([0x89, 0x4d, 0x43, 0x41, 0x50, 0x30, 0x0d, 0x0a]); // "\x89MCAP0\r\n"
const utf8 = new TextDecoder("utf-8", { fatal: true });

const decompressHandlers = {
  zstd: (data, decompressedSize) => {
    const size = Number(decompressedSize);
    const out = zstdDecompress(data, new Uint8Array(size));
    if (out.byteLength !== size) {
      throw new Error(`zstd chunk decompressed to ${out.byteLength} bytes, expected ${size}`);
    }
    return out;
  },
};

// Random-access adapter over an open file, as McapIndexedReader expects.
class FileReadable {
  constructor(handle, size) {
    this.handle = handle;
    this.fileSize = size;
  }
  async size() {
    return BigInt(this.fileSize);
  }
  async read(offset, length) {
    const start = Number(offset);
    const n = Number(length);
    if (start < 0 || start + n > this.fileSize) {
      throw new Error(`read of ${n} bytes at ${start} is past the end of the file (${this.fileSize} bytes)`);
    }
    const buf = new Uint8Array(n);
    let done = 0;
    while (done < n) {
      const { bytesRead } = await this.handle.read(buf, done, n - done, start + done);
      if (bytesRead === 0) throw new Error(`unexpected end of file at ${start + done}`);
      done += bytesRead;
    }
    return buf;
  }
}

class Report {
  constructor(file) {
    this.file = file;
    this.indexed = false;
    this.messages = 0;
    this.perTopic = new Map();
    this.attachments = [];
    this.metadata = [];
    this.errors = [];
    this.errorCount = 0;
  }
  error(text) {
    this.errorCount += 1;
    if (this.errors.length < MAX_ERRORS) this.errors.push(text);
  }
  toJSON() {
    const perTopic = Object.fromEntries([...this.perTopic.entries()].sort(([a], [b]) => (a < b ? -1 : a > b ? 1 : 0)));
    return {
      file: this.file,
      ok: this.errorCount === 0,
      indexed: this.indexed,
      messages: this.messages,
      per_topic: perTopic,
      attachments: this.attachments,
      metadata: this.metadata,
      errors: this.errors,
      error_count: this.errorCount,
    };
  }
}

function parseJson(bytes) {
  return JSON.parse(utf8.decode(bytes));
}

function onMessage(report, channel, message) {
  if (channel === undefined) {
    report.error(`message at log_time ${message.logTime} refers to unknown channel ${message.channelId}`);
    return;
  }
  const seen = report.perTopic.get(channel.topic) ?? 0;
  if (channel.messageEncoding === "json") {
    try {
      parseJson(message.data);
    } catch (e) {
      report.error(`${channel.topic} message #${seen} (log_time ${message.logTime}): payload is not valid JSON: ${e.message}`);
    }
  }
  report.messages += 1;
  report.perTopic.set(channel.topic, seen + 1);
}

function onAttachment(report, attachment) {
  report.attachments.push(attachment.name);
  if (attachment.mediaType === "application/json") {
    try {
      parseJson(attachment.data);
    } catch (e) {
      report.error(`attachment '${attachment.name}': not valid JSON: ${e.message}`);
    }
  }
}

function checkStatistics(report, stats, channelsById) {
  const expect = (what, stated, actual) => {
    if (BigInt(stated) !== BigInt(actual)) report.error(`statistics.${what} is ${stated}, read ${actual}`);
  };
  expect("message_count", stats.messageCount, report.messages);
  expect("attachment_count", stats.attachmentCount, report.attachments.length);
  expect("metadata_count", stats.metadataCount, report.metadata.length);
  for (const [channelId, count] of stats.channelMessageCounts) {
    const channel = channelsById.get(channelId);
    if (channel === undefined) {
      report.error(`statistics count for unknown channel id ${channelId}`);
    } else {
      expect(`channel_message_counts[${channel.topic}]`, count, report.perTopic.get(channel.topic) ?? 0);
    }
  }
}

async function readIndexed(report, reader) {
  report.indexed = true;
  for await (const message of reader.readMessages({ validateCrcs: true })) {
    onMessage(report, reader.channelsById.get(message.channelId), message);
  }
  for await (const attachment of reader.readAttachments({ validateCrcs: true })) {
    onAttachment(report, attachment);
  }
  for await (const metadata of reader.readMetadata()) {
    report.metadata.push(metadata.name);
  }
  if (reader.statistics !== undefined) checkStatistics(report, reader.statistics, reader.channelsById);
}

async function readStream(report, file) {
  report.indexed = false;
  const reader = new McapStreamReader({ decompressHandlers, validateCrcs: true });
  const channelsById = new Map();
  let statistics;
  reader.append(new Uint8Array(await readFile(file)));
  for (let record; (record = reader.nextRecord()); ) {
    switch (record.type) {
      case "Channel":
        channelsById.set(record.id, record);
        break;
      case "Message":
        onMessage(report, channelsById.get(record.channelId), record);
        break;
      case "Attachment":
        onAttachment(report, record);
        break;
      case "Metadata":
        report.metadata.push(record.name);
        break;
      case "Statistics":
        statistics = record;
        break;
      default:
        break;
    }
  }
  if (!reader.done()) {
    report.error(`file ends without a complete footer (${reader.bytesRemaining()} unparsed bytes): truncated?`);
  }
  if (statistics !== undefined) checkStatistics(report, statistics, channelsById);
}

async function checkFile(file) {
  const report = new Report(file);
  let handle;
  try {
    handle = await open(file, "r");
    const { size } = await handle.stat();
    // Clear messages for the two commonest failures, before the library's own.
    const readable = new FileReadable(handle, size);
    const magicAt = async (offset) =>
      offset >= 0 && offset + MCAP_MAGIC.length <= size &&
      (await readable.read(BigInt(offset), BigInt(MCAP_MAGIC.length))).every((b, i) => b === MCAP_MAGIC[i]);
    if (!(await magicAt(0))) {
      report.error("not an MCAP file: it does not start with the MCAP magic");
      return report.toJSON();
    }
    if (size < 2 * MCAP_MAGIC.length || !(await magicAt(size - MCAP_MAGIC.length))) {
      report.error("file does not end with the MCAP magic: truncated, or its writer did not finish");
      return report.toJSON();
    }
    let indexed;
    try {
      indexed = await McapIndexedReader.Initialize({ readable, decompressHandlers });
    } catch (e) {
      // The indexed reader needs a summary section; anything else is a real error.
      if (!/File is not indexed/.test(e.message)) throw e;
    }
    if (indexed !== undefined && indexed.chunkIndexes.length > 0) {
      await readIndexed(report, indexed);
    } else {
      await readStream(report, file);
    }
  } catch (e) {
    report.error(`cannot read file: ${e?.message ?? String(e)}`);
  } finally {
    await handle?.close();
  }
  return report.toJSON();
}

function describe(r) {
  const topics = Object.entries(r.per_topic).map(([t, n]) => `${t}: ${n}`).join(", ");
  let line =
    `${r.ok ? "OK  " : "FAIL"} ${r.file}: ${r.messages} messages${topics ? ` (${topics})` : ""}, ` +
    `${r.attachments.length} attachment(s), ${r.metadata.length} metadata, ` +
    `${r.indexed ? "indexed" : "not indexed"}`;
  if (!r.ok) {
    line += `, ${r.error_count} error(s)`;
    for (const err of r.errors) line += `\n    ${err}`;
    if (r.error_count > r.errors.length) line += `\n    ... ${r.error_count - r.errors.length} more`;
  }
  return line;
}

async function main(argv) {
  const json = argv.includes("--json");
  const files = argv.filter((a) => a !== "--json");
  if (files.length === 0 || files.some((f) => f.startsWith("--"))) {
    console.error("usage: node check_mcap.mjs [--json] FILE...");
    return 2;
  }
  let allOk = true;
  for (const file of files) {
    const result = await checkFile(file);
    allOk &&= result.ok;
    console.log(json ? JSON.stringify(result) : describe(result));
  }
  return allOk ? 0 : 1;
}

process.exitCode = await main(process.argv.slice(2));
