#!/usr/bin/env python3
"""Read MCAP files with Foxglove's Python `mcap` package and check their contents.

usage: check_mcap.py [--json] FILE...

For every file: reads the header, the summary (if any), every schema, channel,
message, attachment and metadata record. Checks that

  * each "jsonschema" schema is valid JSON, an object with "type": "object" at
    the top, contains no "$ref" anywhere, and is itself a valid JSON Schema;
  * each message on a "json" channel is UTF-8 JSON and, when its schema is a
    "jsonschema" schema, validates against it (Draft 2020-12 unless the schema
    names another draft in "$schema"; formats are not checked);
  * each attachment with media type application/json parses as JSON;
  * the Statistics record (if any) agrees with what was read.

With --json prints one JSON object per file:
  {"file", "ok", "indexed", "messages", "per_topic", "attachments",
   "metadata", "errors" (first 20), "error_count"}
where "indexed" says whether the file has a summary with chunk indexes (so
random-access readers can use it).
otherwise one readable line per file (plus its errors). Exit status 0 only if
every file is ok.
"""

import argparse
import json
import sys
from collections import Counter

import jsonschema
from jsonschema.exceptions import SchemaError
from mcap.reader import make_reader

MAX_ERRORS = 20
MCAP_MAGIC = b"\x89MCAP0\r\n"


class Report:
    def __init__(self, path):
        self.path = path
        self.indexed = False
        self.messages = 0
        self.per_topic = Counter()
        self.attachments = []
        self.metadata = []
        self.errors = []
        self.error_count = 0

    def error(self, text):
        self.error_count += 1
        if len(self.errors) < MAX_ERRORS:
            self.errors.append(text)

    def as_dict(self):
        return {
            "file": self.path,
            "ok": self.error_count == 0,
            "indexed": self.indexed,
            "messages": self.messages,
            "per_topic": dict(sorted(self.per_topic.items())),
            "attachments": self.attachments,
            "metadata": self.metadata,
            "errors": self.errors,
            "error_count": self.error_count,
        }


def _reject_constant(name):
    # Python's json accepts NaN/Infinity; JSON (and other readers) do not.
    raise ValueError(f"non-standard JSON constant {name}")


def parse_json(data):
    """Strict JSON from bytes: UTF-8, no NaN/Infinity."""
    return json.loads(bytes(data).decode("utf-8"), parse_constant=_reject_constant)


def ref_paths(node, path="#"):
    """JSON-pointer-ish paths of every "$ref" key in a schema document."""
    found = []
    if isinstance(node, dict):
        for key, value in node.items():
            child = f"{path}/{key}"
            if key == "$ref":
                found.append(child)
            found.extend(ref_paths(value, child))
    elif isinstance(node, list):
        for i, value in enumerate(node):
            found.extend(ref_paths(value, f"{path}/{i}"))
    return found


def build_validator(schema, report):
    """Check one Schema record; return a validator for it, or None."""
    where = f"schema {schema.id} ({schema.name!r})"
    if schema.encoding != "jsonschema":
        return None
    try:
        doc = parse_json(schema.data)
    except ValueError as e:
        report.error(f"{where}: data is not valid JSON: {e}")
        return None
    if not isinstance(doc, dict):
        report.error(f"{where}: top level is {type(doc).__name__}, expected an object")
        return None
    if doc.get("type") != "object":
        report.error(f'{where}: top-level "type" is {doc.get("type")!r}, expected "object"')
    for p in ref_paths(doc):
        report.error(f'{where}: "$ref" not allowed (at {p})')
    cls = jsonschema.validators.validator_for(doc, default=jsonschema.Draft202012Validator)
    try:
        cls.check_schema(doc)
    except SchemaError as e:
        report.error(f"{where}: not a valid {cls.__name__} schema: {e.message}")
        return None
    return cls(doc)


def check_message(schema, channel, message, validators, report):
    where = f"{channel.topic} message #{report.per_topic[channel.topic]} (log_time {message.log_time})"
    if channel.message_encoding != "json":
        return
    try:
        doc = parse_json(message.data)
    except ValueError as e:
        report.error(f"{where}: payload is not valid JSON: {e}")
        return
    if schema is None or schema.encoding != "jsonschema":
        return
    if schema.id not in validators:
        validators[schema.id] = build_validator(schema, report)
    validator = validators[schema.id]
    if validator is None:
        return
    problems = sorted(validator.iter_errors(doc), key=lambda e: list(e.absolute_path))
    if problems:
        first = problems[0]
        more = f" (+{len(problems) - 1} more)" if len(problems) > 1 else ""
        report.error(
            f"{where}: does not match schema {schema.name!r}: {first.message} at {first.json_path}{more}"
        )


def check_statistics(stats, summary, report):
    if stats.message_count != report.messages:
        report.error(f"statistics.message_count is {stats.message_count}, read {report.messages}")
    if stats.attachment_count != len(report.attachments):
        report.error(
            f"statistics.attachment_count is {stats.attachment_count}, read {len(report.attachments)}"
        )
    if stats.metadata_count != len(report.metadata):
        report.error(f"statistics.metadata_count is {stats.metadata_count}, read {len(report.metadata)}")
    # Schema and channel counts can only be compared when the summary repeats them.
    if summary.channels and stats.channel_count != len(summary.channels):
        report.error(f"statistics.channel_count is {stats.channel_count}, summary has {len(summary.channels)}")
    if summary.schemas and stats.schema_count != len(summary.schemas):
        report.error(f"statistics.schema_count is {stats.schema_count}, summary has {len(summary.schemas)}")
    for channel_id, count in stats.channel_message_counts.items():
        channel = summary.channels.get(channel_id)
        topic = channel.topic if channel else None
        if channel is None:
            report.error(f"statistics count for unknown channel id {channel_id}")
        elif count != report.per_topic.get(topic, 0):
            report.error(
                f"statistics.channel_message_counts[{topic}] is {count}, read {report.per_topic.get(topic, 0)}"
            )


def check_file(path):
    report = Report(path)
    try:
        with open(path, "rb") as f:
            # Clear messages for the two commonest failures, before the reader's own.
            if f.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
                report.error("not an MCAP file: it does not start with the MCAP magic")
                return report.as_dict()
            f.seek(max(len(MCAP_MAGIC), f.seek(0, 2) - len(MCAP_MAGIC)))
            if f.read() != MCAP_MAGIC:
                report.error("file does not end with the MCAP magic: truncated, or its writer did not finish")
                return report.as_dict()
            f.seek(0)
            reader = make_reader(f, validate_crcs=True)
            reader.get_header()
            summary = reader.get_summary()
            validators = {}
            report.indexed = summary is not None and len(summary.chunk_indexes) > 0
            if summary is not None:
                for schema in summary.schemas.values():
                    validators[schema.id] = build_validator(schema, report)
                for channel in summary.channels.values():
                    if channel.schema_id != 0 and channel.schema_id not in summary.schemas:
                        report.error(f"channel {channel.id} ({channel.topic}) refers to missing schema {channel.schema_id}")
            first_time = last_time = None
            for schema, channel, message in reader.iter_messages(log_time_order=False):
                check_message(schema, channel, message, validators, report)
                report.messages += 1
                report.per_topic[channel.topic] += 1
                first_time = message.log_time if first_time is None else min(first_time, message.log_time)
                last_time = message.log_time if last_time is None else max(last_time, message.log_time)
            for attachment in reader.iter_attachments():
                report.attachments.append(attachment.name)
                if attachment.media_type == "application/json":
                    try:
                        parse_json(attachment.data)
                    except ValueError as e:
                        report.error(f"attachment {attachment.name!r}: not valid JSON: {e}")
            for metadata in reader.iter_metadata():
                report.metadata.append(metadata.name)
            if summary is not None and summary.statistics is not None:
                check_statistics(summary.statistics, summary, report)
                st = summary.statistics
                if first_time is not None and (first_time, last_time) != (st.message_start_time, st.message_end_time):
                    report.error(
                        f"statistics time range [{st.message_start_time}, {st.message_end_time}] "
                        f"differs from messages [{first_time}, {last_time}]"
                    )
    except Exception as e:  # any read failure becomes an error entry, not a traceback
        kind = type(e).__name__ if type(e).__module__ == "builtins" else f"{type(e).__module__}.{type(e).__name__}"
        report.error(f"cannot read file: {kind}: {e}")
    return report.as_dict()


def describe(result):
    topics = ", ".join(f"{t}: {n}" for t, n in result["per_topic"].items())
    line = (
        f"{'OK  ' if result['ok'] else 'FAIL'} {result['file']}: {result['messages']} messages"
        f"{f' ({topics})' if topics else ''}, {len(result['attachments'])} attachment(s), "
        f"{len(result['metadata'])} metadata, "
        f"{'indexed' if result['indexed'] else 'not indexed'}"
    )
    if not result["ok"]:
        line += f", {result['error_count']} error(s)"
        for err in result["errors"]:
            line += f"\n    {err}"
        if result["error_count"] > len(result["errors"]):
            line += f"\n    ... {result['error_count'] - len(result['errors'])} more"
    return line


def main(argv=None):
    parser = argparse.ArgumentParser(description="Check MCAP files with the Python mcap reader.")
    parser.add_argument("--json", action="store_true", help="one JSON object per file on stdout")
    parser.add_argument("files", nargs="+", metavar="FILE")
    args = parser.parse_args(argv)
    all_ok = True
    for path in args.files:
        result = check_file(path)
        all_ok = all_ok and result["ok"]
        print(json.dumps(result, separators=(",", ":")) if args.json else describe(result), flush=True)
    return 0 if all_ok else 1


if __name__ == "__main__":
    sys.exit(main())
