"""Reads an agglo impact recording with the official Python `mcap` reader and prints what it found as
JSON: channels (topic, schema name, schema encoding, message encoding, count), and checks of every raw
frame against its display messages. Used by tests/recording.rs."""

import base64
import json
import struct
import sys

from mcap.reader import make_reader


def raw_frame(data):
    assert data[:4] == b"AGF1", data[:4]
    step, t_s, d_p = struct.unpack_from("<Qdd", data, 4)
    n, nb, nc, npl = struct.unpack_from("<4I", data, 28)
    off = 44
    pos = struct.unpack_from(f"<{3 * n}f", data, off)
    off += 12 * n
    radius = struct.unpack_from(f"<{n}f", data, off)
    off += 4 * n
    off += 12 * n  # velocities
    bridges = [struct.unpack_from("<IIf", data, off + 12 * k) for k in range(nb)]
    off += 12 * (nb + nc) + 16 * npl
    assert off == len(data), (off, len(data))
    return dict(step=step, t_s=t_s, n=n, bridges=bridges, pos=pos, radius=radius)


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
            raw = raw_frame(m["/agglo/frame"])
            cloud = json.loads(m["/agglo/particles"])
            points = base64.b64decode(cloud["data"])
            assert len(points) == 16 * raw["n"], (len(points), raw["n"])
            first = struct.unpack_from("<4f", points, 0)
            assert list(first) == [raw["pos"][0], raw["pos"][1], raw["pos"][2], raw["radius"][0]]
            lines = json.loads(m["/agglo/tensile_bridges"])["entities"][0]["lines"]
            drawn = sum(len(line["points"]) // 2 for line in lines)
            tensile = sum(1 for b in raw["bridges"] if b[2] > 0)
            stress = json.loads(m["/agglo/stress"])
            out["frames"].append(
                dict(step=raw["step"], t_s=raw["t_s"], n=raw["n"], bridges=len(raw["bridges"]),
                     tensile=tensile, drawn=drawn, stress_bridges=stress["n_bridges"],
                     stress_t_s=stress["t_s"])
            )
    json.dump(out, sys.stdout)


if __name__ == "__main__":
    main(sys.argv[1])
