"""Reads the link frames a run of URDF arms writes to run.mcap (`/master/links`, `/slave/links`,
Foxglove's `foxglove.FrameTransforms`) with Python's `mcap` reader, for tests/mcap.rs.

Prints one JSON object: per topic the schema name and message count, the frames of each topic's
first message, and how far each arm's tip frame lies from the tip its kinematics channel carried
at the same tick (`/master/handle`, `/slave/tool`), m: the frames are the arm's forward
kinematics at the joints its telemetry carried, so the two agree.

    arm_frames.py FILE
"""

import json
import math
import sys

from mcap.reader import make_reader


def main():
    path = sys.argv[1]
    tips = {"/master/handle": {}, "/slave/tool": {}}
    frames = {"/master/links": [], "/slave/links": []}
    schemas = {}
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            if channel.topic in tips:
                document = json.loads(message.data)
                tips[channel.topic][document["header"]["tick"]] = document["x"][:3]
            elif channel.topic in frames:
                schemas[channel.topic] = schema.name
                frames[channel.topic].append((message.log_time, json.loads(message.data)))
    report = {"topics": {}, "tip_error": {}}
    for (topic, messages), kinematics in zip(frames.items(), tips):
        report["topics"][topic] = {"schema": schemas.get(topic), "count": len(messages)}
        if not messages:
            continue
        first = messages[0][1]["transforms"]
        report["topics"][topic]["frames"] = [
            [t["parent_frame_id"], t["child_frame_id"]] for t in first
        ]
        # The tick a message is of: the kinematics sample with the same log time (teleop sim
        # stamps both with the tick's simulated time).
        by_time = {}
        worst = 0.0
        for log_time, document in messages:
            tip = document["transforms"][-1]["translation"]
            tick = round(log_time / 1e6)
            x = tips[kinematics].get(tick)
            if x is None:
                continue
            worst = max(worst, math.dist([tip["x"], tip["y"], tip["z"]], x))
            by_time[tick] = True
        report["tip_error"][topic] = {"max": worst, "compared": len(by_time)}
    print(json.dumps(report))


if __name__ == "__main__":
    main()
