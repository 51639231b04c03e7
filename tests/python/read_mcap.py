"""Reads a run.mcap with Python's `mcap` reader (an independent implementation) for tests/mcap.rs.

Checks what only a JSON Schema tool can (every schema is valid JSON Schema, every message read
validates against its topic's schema and has no field its schema does not describe) and prints what the Rust test compares with the run: per
topic the message count, the schema's name and top-level fields, and the metadata, as one JSON
object on stdout.

    read_mcap.py FILE            the whole file through its summary (seeking reader)
    read_mcap.py --stream FILE   record by record from the start, as far as the file is
                                 readable (a killed writer's file has no summary or footer)
"""

import json
import sys

import jsonschema
from mcap.reader import NonSeekingReader, make_reader


def validators(schemas):
    """A validator per schema id; fails if a schema is not valid JSON Schema."""
    out = {}
    for schema_id, schema in schemas.items():
        if schema.encoding != "jsonschema":
            raise SystemExit(f"schema {schema.name}: encoding {schema.encoding!r}")
        document = json.loads(schema.data)
        cls = jsonschema.validators.validator_for(document)
        cls.check_schema(document)
        out[schema_id] = cls(document)
    return out


def undescribed(document, schema, path=""):
    """The fields of `document` that `schema` does not list (the schemas allow additional
    properties, so validation alone would not notice a message that outgrew its schema)."""
    properties = schema.get("properties")
    if not isinstance(document, dict) or properties is None:
        return []
    out = [f"{path}{k}" for k in document if k not in properties]
    for k, v in document.items():
        if k in properties:
            out += undescribed(v, properties[k], f"{path}{k}.")
    return out


def read_messages(reader, report):
    """Every message, each parsed as JSON and validated against its channel's schema."""
    counts = {}
    checks = {}
    error = None
    try:
        # In file order: a time-ordered read of a stream sorts it whole, and a torn end would
        # then yield nothing.
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            if channel.message_encoding != "json":
                raise SystemExit(f"{channel.topic}: encoding {channel.message_encoding!r}")
            if schema.id not in checks:
                checks[schema.id] = validators({schema.id: schema})[schema.id]
            document = json.loads(message.data)
            checks[schema.id].validate(document)
            extra = undescribed(document, checks[schema.id].schema)
            if extra:
                raise SystemExit(f"{channel.topic}: fields not in {schema.name}: {extra}")
            if message.publish_time > message.log_time and channel.topic not in report["clock_ahead"]:
                report["clock_ahead"].append(channel.topic)
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    except (jsonschema.ValidationError, SystemExit, json.JSONDecodeError):
        raise
    except Exception as e:  # the end of a truncated file: what came before it is complete
        error = f"{type(e).__name__}: {e}"
    report["messages"] = counts
    report["validated"] = sum(counts.values())
    report["stopped_by"] = error


def main():
    args = sys.argv[1:]
    stream = args[:1] == ["--stream"]
    path = args[-1]
    report = {"clock_ahead": []}
    with open(path, "rb") as f:
        if stream:
            read_messages(NonSeekingReader(f), report)
            print(json.dumps(report))
            return
        reader = make_reader(f)
        summary = reader.get_summary()
        if summary is None:
            raise SystemExit(f"{path}: no summary")
        validators(summary.schemas)
        report["topics"] = {
            c.topic: {
                "schema": summary.schemas[c.schema_id].name,
                "count": summary.statistics.channel_message_counts.get(c.id, 0),
                "fields": sorted(json.loads(summary.schemas[c.schema_id].data)["properties"]),
            }
            for c in summary.channels.values()
        }
        report["compression"] = sorted({i.compression for i in summary.chunk_indexes})
        report["metadata"] = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        read_messages(reader, report)
    print(json.dumps(report))


if __name__ == "__main__":
    main()
