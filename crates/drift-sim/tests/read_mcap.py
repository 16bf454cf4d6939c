#!/usr/bin/env python3
"""Reads an MCAP log with the Python `mcap` package and prints what it holds, as JSON.

Usage: read_mcap.py LOG.mcap

It opens the file with CRC validation (`make_reader(f, validate_crcs=True)`), iterates every
message, parses each as JSON and prints one JSON object on stdout:

    {"counts": {"/car/pose": 15000, ...},        # messages seen per topic
     "summary_counts": {"/car/pose": 15000, ...},  # the summary's statistics per topic
     "schemas": {"/car/pose": "foxglove.PoseInFrame", ...},
     "message_count": 75151, "chunk_count": 57,
     "start_time": 0, "end_time": 149990000000,    # log times [ns]
     "monotonic": true}                            # log times never decrease

It exits non-zero (with a message on stderr) if the file is unreadable, a CRC fails, a
message is not valid JSON or uses an encoding other than json/jsonschema, or the counts seen
differ from the summary's. Requires `pip install mcap` (tested with mcap 1.6.0).
"""

import json
import sys

from mcap.reader import make_reader


def main(argv):
    if len(argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    path = argv[1]
    counts = {}
    schemas = {}
    last_time = None
    monotonic = True
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        if summary is None or summary.statistics is None:
            print(f"{path}: no summary section", file=sys.stderr)
            return 1
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            topic = channel.topic
            if channel.message_encoding != "json":
                print(f"{path}: {topic}: message encoding {channel.message_encoding!r}", file=sys.stderr)
                return 1
            if schema is None or schema.encoding != "jsonschema":
                print(f"{path}: {topic}: schema is not jsonschema", file=sys.stderr)
                return 1
            try:
                json.loads(message.data)
            except ValueError as e:
                print(f"{path}: {topic}: message {message.sequence} is not JSON: {e}", file=sys.stderr)
                return 1
            json.loads(schema.data)
            counts[topic] = counts.get(topic, 0) + 1
            schemas[topic] = schema.name
            if last_time is not None and message.log_time < last_time:
                monotonic = False
            last_time = message.log_time

    stats = summary.statistics
    summary_counts = {
        summary.channels[cid].topic: n for cid, n in stats.channel_message_counts.items()
    }
    result = {
        "counts": dict(sorted(counts.items())),
        "summary_counts": dict(sorted(summary_counts.items())),
        "schemas": dict(sorted(schemas.items())),
        "message_count": stats.message_count,
        "chunk_count": stats.chunk_count,
        "start_time": stats.message_start_time,
        "end_time": stats.message_end_time,
        "monotonic": monotonic,
    }
    print(json.dumps(result, indent=2))
    if summary_counts != counts or stats.message_count != sum(counts.values()):
        print(f"{path}: counts read {counts} differ from the summary {summary_counts}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
