"""Reads a trial's MCAP log with the `mcap` package (CRCs validated) and prints a JSON
summary for the Rust end-to-end tests: topics, schema names, metadata, the first
base->hole transform, the result record, and every message checked against its own
JSON Schema (types, required fields, nested objects and arrays)."""

import json
import sys

from mcap.reader import make_reader

TYPES = {
    "object": dict, "array": list, "string": str, "boolean": bool,
    "number": (int, float), "integer": int,
}


def violations(value, schema, where="$"):
    kind = schema.get("type")
    if kind and not isinstance(value, TYPES[kind]) or (kind in ("number", "integer") and isinstance(value, bool)):
        return [f"{where}: expected {kind}, got {type(value).__name__}"]
    found = []
    if kind == "object":
        for key in schema.get("required", []):
            if key not in value:
                found.append(f"{where}: missing {key}")
        for key, sub in schema.get("properties", {}).items():
            if key in value:
                found += violations(value[key], sub, f"{where}.{key}")
    if kind == "array" and "items" in schema:
        for i, item in enumerate(value[:50]):
            found += violations(item, schema["items"], f"{where}[{i}]")
    if "enum" in schema and value not in schema["enum"]:
        found.append(f"{where}: {value!r} not in {schema['enum']}")
    return found


def main(path):
    summary = {"topics": {}, "schemas": {}, "problems": [], "metadata": {}, "hole": None,
               "result": None, "monotonic": True, "estimates": 0}
    last = {}
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            topic = channel.topic
            summary["topics"][topic] = summary["topics"].get(topic, 0) + 1
            summary["schemas"][topic] = schema.name
            data = json.loads(message.data)
            for problem in violations(data, json.loads(schema.data))[:3]:
                summary["problems"].append(f"{topic}: {problem}")
            if message.log_time < last.get(topic, 0):
                summary["monotonic"] = False
            last[topic] = message.log_time
            if schema.name == "foxglove.FrameTransform" and data["child_frame_id"] == "hole" and summary["hole"] is None:
                summary["hole"] = data
            if topic == "/tf_estimate":
                summary["estimates"] += 1
            if topic == "/result":
                summary["result"] = data["record"]
        f.seek(0)
        for record in make_reader(f, validate_crcs=True).iter_metadata():
            summary["metadata"][record.name] = dict(record.metadata)
    print(json.dumps(summary))


if __name__ == "__main__":
    main(sys.argv[1])
