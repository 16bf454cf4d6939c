#!/usr/bin/env python3
"""Reads a car log (drift-onboard's MCAP) with the Python `mcap` package; prints JSON.

Usage: read_car_log.py complete LOG.mcap
       read_car_log.py prefix LOG.mcap.partial

`complete`: the file must be whole: opened with CRC validation and its summary, every message
JSON, the counts read equal to the summary's statistics, and a streaming reader in log-time
order reading the same; exits non-zero otherwise.
`prefix`: a log whose writer was killed: streamed from the start with CRC validation until the
first record that cannot be read (the unfinished chunk); reports what came before it.

Prints {"counts": {topic: n}, "events": [event, ...], "last_time": seconds, "complete": bool,
"last_telemetry": the last /telemetry message}.
Requires `pip install mcap` (tested with mcap 1.6.0).
"""

import json
import sys

from mcap.reader import NonSeekingReader, make_reader


def collect(messages, result):
    for _schema, channel, message in messages:
        data = json.loads(message.data)
        topic = channel.topic
        result["counts"][topic] = result["counts"].get(topic, 0) + 1
        result["last_time"] = max(result["last_time"], message.log_time / 1e9)
        if topic == "/events":
            result["events"].append(data)
        if topic == "/telemetry":
            result["last_telemetry"] = data


def main(argv):
    if len(argv) != 3 or argv[1] not in ("complete", "prefix"):
        print(__doc__, file=sys.stderr)
        return 2
    mode, path = argv[1], argv[2]
    result = {"counts": {}, "events": [], "last_time": 0.0, "complete": False}
    with open(path, "rb") as f:
        if mode == "complete":
            reader = make_reader(f, validate_crcs=True)
            summary = reader.get_summary()
            if summary is None or summary.statistics is None:
                print(f"{path}: no summary section", file=sys.stderr)
                return 1
            collect(reader.iter_messages(log_time_order=False), result)
            stats = summary.statistics
            expected = {
                summary.channels[cid].topic: n
                for cid, n in stats.channel_message_counts.items()
            }
            if expected != result["counts"]:
                print(f"{path}: read {result['counts']}, summary {expected}", file=sys.stderr)
                return 1
            # A streaming reader in log-time order reads the same messages.
            f.seek(0)
            streamed = {"counts": {}, "events": [], "last_time": 0.0}
            collect(
                NonSeekingReader(f, validate_crcs=True).iter_messages(log_time_order=True),
                streamed,
            )
            if streamed["counts"] != result["counts"]:
                print(f"{path}: streamed {streamed['counts']}, summary {expected}", file=sys.stderr)
                return 1
            result["complete"] = True
        else:
            try:
                collect(
                    NonSeekingReader(f, validate_crcs=True).iter_messages(log_time_order=False),
                    result,
                )
                result["complete"] = True
            except Exception as e:  # the unfinished chunk at the end
                result["stopped_by"] = f"{type(e).__name__}: {e}"
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
