"""Reads an MCAP log written by `seadock track --mcap` with the Python `mcap`
package (Foxglove's reader, no code of seadock's) and checks its topics,
schemas, message counts and contents. Exits non-zero with the reason on the
first failure.

usage: python3 mcap_check.py RUN.mcap FRAMES
"""

import base64
import collections
import io
import json
import sys

from mcap.reader import make_reader
from mcap.records import Message
from mcap.stream_reader import StreamReader

TOPICS = {
    "/tf": ("foxglove.FrameTransform", 3),
    "/marker/pose": ("foxglove.PoseInFrame", 1),
    "/camera/left/image": ("foxglove.CompressedImage", 1),
    "/camera/right/image": ("foxglove.CompressedImage", 1),
    "/marker/balls": ("foxglove.SceneUpdate", 1),
    "/seadock/telemetry": ("seadock.Telemetry", 1),
}


def check(cond, what):
    if not cond:
        sys.exit(f"mcap_check: {what}")


def main(path, frames):
    data = open(path, "rb").read()
    reader = make_reader(io.BytesIO(data))
    summary = reader.get_summary()
    check(summary is not None, "no summary section")
    topics = {ch.topic: summary.schemas[ch.schema_id] for ch in summary.channels.values()}
    check(set(topics) == set(TOPICS), f"topics {sorted(topics)}")
    for topic, schema in topics.items():
        check(schema.name == TOPICS[topic][0], f"{topic}: schema {schema.name}")
        check(schema.encoding == "jsonschema", f"{topic}: schema encoding {schema.encoding}")
        json.loads(schema.data)
    check(all(ch.message_encoding == "json" for ch in summary.channels.values()), "encoding")
    counts = collections.Counter()
    children = set()
    last_time = -1
    for schema, channel, message in reader.iter_messages(log_time_order=True):
        counts[channel.topic] += 1
        m = json.loads(message.data)
        check(message.log_time >= last_time, "log times out of order")
        last_time = message.log_time
        if schema.name == "foxglove.FrameTransform":
            children.add(m["child_frame_id"])
            check(m["parent_frame_id"] == "vehicle", "tf parent")
            t = m["translation"]
            # Metres: the marker is within a few metres of the vehicle.
            check(all(abs(t[k]) < 5 for k in "xyz"), f"translation {t}")
            q = m["rotation"]
            check(abs(sum(q[k] ** 2 for k in "xyzw") - 1) < 1e-6, f"rotation {q}")
        elif schema.name == "foxglove.CompressedImage":
            check(m["format"] == "jpeg", "image format")
            check(base64.b64decode(m["data"])[:2] == b"\xff\xd8", "not a JPEG")
        elif schema.name == "foxglove.SceneUpdate":
            spheres = m["entities"][0]["spheres"]
            check(len(spheres) == 3 and m["entities"][0]["frame_id"] == "marker", "balls")
        elif schema.name == "foxglove.PoseInFrame":
            check(m["frame_id"] == "vehicle" and "orientation" in m["pose"], "pose")
        elif schema.name == "seadock.Telemetry":
            check(-1 <= m["fitness"] <= 1 and isinstance(m["detected"], bool), "telemetry")
    for topic, (_, per_frame) in TOPICS.items():
        check(counts[topic] == per_frame * frames, f"{topic}: {counts[topic]} messages")
    check(children == {"marker", "left_camera", "right_camera"}, f"frames {children}")
    check(summary.statistics.chunk_count >= 2, "written in one chunk, not incrementally")
    # A run killed mid-way leaves the file cut short: every chunk before the
    # cut still reads.
    # Cut inside the last chunk.
    last = max(c.chunk_start_offset for c in summary.chunk_indexes)
    cut = io.BytesIO(data[: last + 100])
    read = 0
    try:
        for record in StreamReader(cut).records:
            if isinstance(record, Message):
                read += 1
    except Exception:
        pass
    total = sum(counts.values())
    check(0 < read < total, f"cut file: {read} of {total} messages")
    print(f"mcap_check: {path}: {total} messages on {len(topics)} topics, "
          f"{summary.statistics.chunk_count} chunks; cut in the last chunk: {read} read")


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]))
