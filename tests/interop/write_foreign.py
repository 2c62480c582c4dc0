"""Writes MCAP files the way other tools do, with Foxglove's Python writer, so that seastate's
reader and `inspect` are tested on files it did not write.

    python write_foreign.py OUTDIR

Each file: two JSON channels with a jsonschema schema, one binary channel ("protobuf"
encoding with an opaque schema), one JSON channel without a schema, a JSON attachment and a
metadata record. Message counts per topic are fixed: /json/a 50, /json/b 20, /binary 30,
/schemaless 5.
"""
import json
import os
import sys

from mcap.writer import CompressionType, IndexType, Writer

SCHEMA = {
    "title": "other.Sample",
    "type": "object",
    "properties": {"t": {"type": "number"}, "value": {"type": "number"}},
    "required": ["t", "value"],
}

VARIANTS = {
    "lz4-chunks.mcap": dict(compression=CompressionType.LZ4, chunk_size=512),
    "uncompressed-chunks.mcap": dict(compression=CompressionType.NONE, chunk_size=256),
    "unchunked.mcap": dict(use_chunking=False),
    "no-index.mcap": dict(
        index_types=IndexType.NONE,
        use_statistics=False,
        use_summary_offsets=False,
        repeat_channels=False,
        repeat_schemas=False,
    ),
}


def write(path, options):
    with open(path, "wb") as f:
        w = Writer(f, **options)
        w.start(profile="", library="foreign-writer")
        sid = w.register_schema("other.Sample", "jsonschema", json.dumps(SCHEMA).encode())
        pid = w.register_schema("other.Blob", "protobuf", b"\x0a\x04blob")
        a = w.register_channel("/json/a", "json", sid)
        b = w.register_channel("/json/b", "json", sid, metadata={"unit": "m"})
        c = w.register_channel("/binary", "protobuf", pid)
        d = w.register_channel("/schemaless", "json", 0)
        for i in range(50):
            t = i * 20_000_000
            w.add_message(a, log_time=t, publish_time=t, sequence=i, data=json.dumps({"t": i * 0.02, "value": i}).encode())
            if i < 20:
                w.add_message(b, log_time=t + 1, publish_time=t + 1, data=json.dumps({"t": i * 0.02, "value": -i}).encode())
            if i < 30:
                w.add_message(c, log_time=t + 2, publish_time=t + 2, data=bytes([i, 255 - i, 0, 7]))
            if i < 5:
                w.add_message(d, log_time=t + 3, publish_time=t + 3, data=b'{"note": "free"}')
        w.add_attachment(create_time=1, log_time=2, name="setup.json", media_type="application/json", data=b'{"basin": "MC-lab"}')
        w.add_metadata("operator", {"name": "lab"})
        w.finish()


def main():
    out = sys.argv[1]
    os.makedirs(out, exist_ok=True)
    for name, options in VARIANTS.items():
        write(os.path.join(out, name), options)
        print(name)


if __name__ == "__main__":
    main()
