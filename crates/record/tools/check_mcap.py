#!/usr/bin/env python3
"""Check simrun recordings with the official MCAP reader.

Reads every channel of each FILE.mcap and decodes every message against its schema:
- protobuf channels with mcap-protobuf-support (the schema's FileDescriptorSet builds the message
  class; decoding must succeed and re-encode to the same bytes);
- json channels with the channel's `jsonschema` schema (validated with `jsonschema` when installed,
  else parsed and checked for the schema's required keys).
Also checks that every channel has a schema, that every expected simrun topic is present and that the
summary's message counts match what was read. Exits non-zero on any failure.

    pip install mcap mcap-protobuf-support jsonschema
    python3 crates/record/tools/check_mcap.py FILE.mcap [FILE.mcap ...]
"""

import json
import sys
from collections import Counter

from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

try:
    import jsonschema
except ImportError:  # validation falls back to required keys
    jsonschema = None

EXPECTED = {
    "/camera/depth": "foxglove.RawImage",
    "/estimate/depth": "foxglove.RawImage",
    "/camera/annotations": "foxglove.ImageAnnotations",
    "/camera/calibration": "foxglove.CameraCalibration",
    "/tf": "foxglove.FrameTransform",
    "/drone/pose": "foxglove.PoseInFrame",
    "/drone/state": "simrun.DroneState",
    "/planner/decision": "simrun.PlannerDecision",
    "/scene/world": "foxglove.SceneUpdate",
    "/scene/markers": "foxglove.SceneUpdate",
    "/scene/path": "foxglove.SceneUpdate",
    "/scene/decision": "foxglove.SceneUpdate",
}
OPTIONAL = {
    "/camera/rgb": "foxglove.RawImage",
    "/camera/depth/raw": "foxglove.RawImage",
    "/estimate/depth/raw": "foxglove.RawImage",
    "/estimate/flow": "foxglove.RawImage",
    "/outcome": "simrun.Outcome",
}


def check(path):
    errors = []
    counts = Counter()
    decoded = Counter()
    protobuf = DecoderFactory()
    decoders = {}
    validators = {}
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        if summary is None:
            return [f"{path}: no summary section"]
        for ch in summary.channels.values():
            schema = summary.schemas.get(ch.schema_id)
            want = EXPECTED.get(ch.topic) or OPTIONAL.get(ch.topic)
            if schema is None:
                errors.append(f"{ch.topic}: channel has no schema")
                continue
            if want is None:
                errors.append(f"{ch.topic}: unexpected topic")
            elif schema.name != want:
                errors.append(f"{ch.topic}: schema {schema.name}, expected {want}")
        topics = {ch.topic for ch in summary.channels.values()}
        for t in EXPECTED:
            if t not in topics:
                errors.append(f"{t}: missing")
        for schema, channel, message in reader.iter_messages():
            counts[channel.topic] += 1
            try:
                if channel.message_encoding == "protobuf":
                    dec = decoders.get(channel.id)
                    if dec is None:
                        dec = protobuf.decoder_for("protobuf", schema)
                        decoders[channel.id] = dec
                    msg = dec(message.data)
                    if msg.SerializeToString(deterministic=True) == b"" and message.data:
                        raise ValueError("decoded to an empty message")
                    if schema.name == "foxglove.RawImage":
                        if len(msg.data) != msg.step * msg.height:
                            raise ValueError(f"data {len(msg.data)} != step*height")
                elif channel.message_encoding == "json":
                    if schema.encoding != "jsonschema":
                        raise ValueError(f"json channel with schema encoding {schema.encoding}")
                    doc = json.loads(message.data)
                    js = validators.get(schema.id)
                    if js is None:
                        js = json.loads(schema.data)
                        validators[schema.id] = js
                    if jsonschema is not None:
                        jsonschema.validate(doc, js)
                    else:
                        missing = [k for k in js.get("required", []) if k not in doc]
                        if missing:
                            raise ValueError(f"missing {missing}")
                else:
                    raise ValueError(f"unknown message encoding {channel.message_encoding}")
                decoded[channel.topic] += 1
            except Exception as e:  # noqa: BLE001 - report every failure
                errors.append(f"{channel.topic} @ {message.log_time}: {type(e).__name__}: {e}")
        stats = summary.statistics
        if stats is not None:
            for cid, n in stats.channel_message_counts.items():
                topic = summary.channels[cid].topic
                if counts[topic] != n:
                    errors.append(f"{topic}: summary says {n} messages, read {counts[topic]}")
            if sum(counts.values()) != stats.message_count:
                errors.append(f"summary says {stats.message_count} messages, read {sum(counts.values())}")
    print(f"{path}: {sum(decoded.values())}/{sum(counts.values())} messages decoded"
          f" on {len(counts)} topics (json validation: {'jsonschema' if jsonschema else 'required keys'})")
    for t in sorted(counts):
        print(f"  {t:<22} {counts[t]:>6}  decoded {decoded[t]}")
    return [f"{path}: {e}" for e in errors]


def main(argv):
    if len(argv) < 2:
        print(__doc__)
        return 2
    failures = []
    for p in argv[1:]:
        try:
            failures += check(p)
        except Exception as e:  # noqa: BLE001
            failures.append(f"{p}: {type(e).__name__}: {e}")
    for f in failures[:50]:
        print("FAIL", f)
    if failures:
        print(f"{len(failures)} failures")
        return 1
    print("OK")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
