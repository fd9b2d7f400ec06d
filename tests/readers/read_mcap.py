"""Reads an agglo impact recording with the official Python `mcap` reader and prints what it found as
JSON: channels (topic, schema name, schema encoding, message encoding, count), and checks of every raw
frame (decoded by the repository's `agglo` Python package) against its display messages. Used by
tests/recording.rs."""

import base64
import json
import struct
import sys

from mcap.reader import make_reader

import agglo


def main(path):
    out = {"channels": {}, "frames": []}
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        for ch in summary.channels.values():
            schema = summary.schemas.get(ch.schema_id)
            out["channels"][ch.topic] = {
                "schema": schema.name if schema else "",
                "schema_encoding": schema.encoding if schema else "",
                "message_encoding": ch.message_encoding,
                "count": summary.statistics.channel_message_counts.get(ch.id, 0),
                "metadata": dict(ch.metadata),
            }
        by_time = {}
        for schema, ch, msg in reader.iter_messages():
            by_time.setdefault(msg.log_time, {})[ch.topic] = msg.data
        for t in sorted(by_time):
            m = by_time[t]
            if "/agglo/frame" not in m:
                continue
            raw = agglo.decode_frame(m["/agglo/frame"])
            n = len(raw.pos_m)
            cloud = json.loads(m["/agglo/particles"])
            points = base64.b64decode(cloud["data"])
            assert len(points) == 16 * n, (len(points), n)
            first = struct.unpack_from("<4f", points, 0)
            assert list(first) == [*raw.pos_m[0].tolist(), float(raw.radius_m[0])]
            lines = json.loads(m["/agglo/tensile_bridges"])["entities"][0]["lines"]
            drawn = sum(len(line["points"]) // 2 for line in lines)
            tensile = int((raw.bridges["tension_n"] > 0).sum())
            stress = json.loads(m["/agglo/stress"])
            out["frames"].append(
                dict(step=raw.step, t_s=raw.t_s, n=n, bridges=len(raw.bridges),
                     tensile=tensile, drawn=drawn, stress_bridges=stress["n_bridges"],
                     stress_t_s=stress["t_s"])
            )
        out["layout_is_the_package_s"] = (
            out["channels"]["/agglo/frame"]["metadata"].get("layout") == agglo.FRAME_LAYOUT
        )
    json.dump(out, sys.stdout)


if __name__ == "__main__":
    main(sys.argv[1])
