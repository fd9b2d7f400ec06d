#!/usr/bin/env python3
"""Cost of the step against size, on one node: `agglo bench` on jittered simple-cubic balls of 4,000 to
1,000,000 particles, wet and dry, on 1 and 2 threads. Prints a Markdown table: particle-steps per
second, peak memory (and per particle), listed pairs and bridges per particle, and the time of the force
walk per listed pair.

The balls are lattices, not packings: a simple-cubic lattice of spacing 0.8 mm, diameters uniform in
[0.76, 0.798] mm, every coordinate jittered by up to ±2 µm (seeded), cut to a sphere. Its axial
neighbours are within the paper's rupture distance (0.05 d_min = 30 µm) or touching (by at most
0.25 % of a diameter), so it has about
three listed pairs per particle and two to three bridges, like the paper's packings (3.5 and 2.8 at
31,470), but another structure: give the pairs per particle beside every figure.

    python3 tests/bench/size_table.py [--agglo target/release/agglo] [--sizes 4000 31470 250000 1000000]

Each run is one `agglo bench --agglomerate-csv ... --particle-order morton --json`, with enough steps
for about 4e7 particle-steps dry and 1.2e7 wet (at least 100: the first steps touch every column for the first time). Runs need a quiet machine: the host's
noise is ±30 % on a single run, so repeat the table (`--repeat`) and read the medians.
"""

import argparse
import json
import math
import os
import random
import statistics
import subprocess
import sys
import tempfile

SPACING_M = 0.8e-3
D_RANGE_M = (0.76e-3, 0.798e-3)
JITTER_M = 2e-6


def write_ball(path, n, seed=1):
    """A jittered simple-cubic ball of about `n` particles, as `id,x,y,z,d` (metres); its count."""
    rng = random.Random(seed)
    radius = SPACING_M * (3.0 * n / (4.0 * math.pi)) ** (1.0 / 3.0)
    m = int(radius / SPACING_M) + 1
    count = 0
    with open(path, "w") as f:
        f.write("id,x,y,z,d\n")
        for i in range(-m, m + 1):
            for j in range(-m, m + 1):
                for k in range(-m, m + 1):
                    x, y, z = i * SPACING_M, j * SPACING_M, k * SPACING_M
                    if x * x + y * y + z * z > radius * radius:
                        continue
                    x += rng.uniform(-JITTER_M, JITTER_M)
                    y += rng.uniform(-JITTER_M, JITTER_M)
                    z += rng.uniform(-JITTER_M, JITTER_M) + radius + SPACING_M
                    d = rng.uniform(*D_RANGE_M)
                    f.write(f"{count},{x:.9e},{y:.9e},{z:.9e},{d:.9e}\n")
                    count += 1
    return count


def bench(agglo, csv, n, wet, threads):
    steps = max(100, int((1.2e7 if wet else 4e7) / n))
    cmd = [agglo, "bench", "--agglomerate-csv", csv, "--threads", str(threads), "--steps", str(steps),
           "--particle-order", "morton", "--json", "-q"]
    if not wet:
        cmd.append("--dry")
    run = subprocess.run(cmd, capture_output=True, text=True)
    if run.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed:\n{run.stderr}")
    return json.loads(run.stdout)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--agglo", default="target/release/agglo")
    ap.add_argument("--sizes", type=int, nargs="+", default=[4000, 31470, 250000, 1000000])
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--repeat", type=int, default=1, help="runs of each row (the table gives medians)")
    args = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.sizes:
            csv = os.path.join(tmp, f"ball_{n}.csv")
            count = write_ball(csv, n)
            for wet in (False, True):
                for t in args.threads:
                    runs = [bench(args.agglo, csv, count, wet, t) for _ in range(args.repeat)]
                    med = lambda f: statistics.median(f(r) for r in runs)
                    pairs = runs[0]["pairs_per_particle"] * count
                    walk = med(lambda r: (r["phases_s"]["pair_walk_sums_kick"] + r["phases_s"]["crossing_pairs"])
                               / r["steps"])
                    rows.append({
                        "n": count, "law": "wet" if wet else "dry", "threads": t,
                        "ps": med(lambda r: r["particle_steps_per_s"]),
                        "mem": med(lambda r: r["peak_rss_bytes"]),
                        "pairs": runs[0]["pairs_per_particle"], "bridges": runs[0]["bridges_per_particle"],
                        "ns_pair": 1e9 * walk / pairs,
                    })
                    r = rows[-1]
                    print(f"  {count} {r['law']} {t}t: {r['ps']:.3e} particle-steps/s, {r['mem'] / 1e6:.0f} MB",
                          file=sys.stderr, flush=True)
    print("| particles | law | threads | particle-steps/s | peak memory | per particle | pairs/particle "
          "| bridges/particle | force walk per listed pair |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['n']:,} | {r['law']} | {r['threads']} | {r['ps']:.3g} | {r['mem'] / 1e6:,.0f} MB "
              f"| {r['mem'] / r['n'] / 1e3:.1f} kB | {r['pairs']:.2f} | {r['bridges']:.2f} | {r['ns_pair']:.0f} ns |")


if __name__ == "__main__":
    main()
