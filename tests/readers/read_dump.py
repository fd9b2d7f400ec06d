"""Reads an `agglo export --format lammps-dump` file with OVITO; prints JSON.

Usage: read_dump.py DIR/impact.dump
Per frame: the timestep, the particle count, the first particle's position, radius and velocity (in id
order), and the sums of the radii and of v_z.
"""
import json
import sys

from ovito.io import import_file

pipeline = import_file(sys.argv[1])
frames = []
for k in range(pipeline.source.num_frames):
    data = pipeline.compute(k)
    p = data.particles
    order = sorted(range(p.count), key=lambda i: p.identifiers[i])
    first = order[0]
    frames.append(
        {
            "timestep": int(data.attributes["Timestep"]),
            "count": p.count,
            "first_position": [float(x) for x in p.positions[first]],
            "first_radius": float(p["Radius"][first]),
            "first_velocity": [float(x) for x in p["Velocity"][first]],
            "radius_sum": float(sum(p["Radius"])),
            "vz_sum": float(sum(v[2] for v in p["Velocity"])),
        }
    )
print(json.dumps(frames))
