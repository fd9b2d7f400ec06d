#!/usr/bin/env python3
"""agglo beside LAMMPS and LIGGGHTS on the same impact, on the same cores.

For each agglomerate (an agglomerate CSV, or PIPELINE.toml:CASE from its store), this

1. runs `agglo bench --dry --json --write-csv` (1 and 2 threads): the impact of the agglomerate as the
   impact stage places it (lowest surface 0.01 d_min above the plane, every particle moving down at the
   arrival velocity v_start, gravity), and writes those particles;
2. runs the same particles in LAMMPS (`pair_style granular`: hooke with absolute damping, linear_history
   tangential spring, mu = 0.5; `fix wall/gran` plane; `nve/sphere`) and in LIGGGHTS
   (`model hooke/stiffness tangential history absolute_damping on`), on 1 and 2 MPI ranks, same time step,
   same number of steps, the same Verlet skin (d_min/10);
3. agglo wet (bridges, lubrication, stress sampling) beside LIGGGHTS with `cohesion easo/capillary/viscous`
   (surface tension and viscosity of the paper, bridges on contact, rupture near 0.05 d_min);
4. prints particle-steps per second for each, the ratios to agglo, and the final kinetic energy and
   centre-of-mass velocity of the dry runs, which must agree (within a few percent) for the comparison to
   be one of the same physics.

Installs lammps and liggghts from Debian's packages when missing (root). Usage:

    tests/bench/peers/side_by_side.py [--steps 20000] [--threads 1,2] [--agglo target/release/agglo]
        SOURCE [SOURCE...]      (SOURCE: file.csv, or pipelines/quick.toml:0)

Results (JSON, one object per run) go to --out (default: /tmp/agglo-peers/results.json).
"""

import argparse
import json
import math
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

# The paper's dry contact law (docs/MODEL.md, Table I) and liquid.
K_N = 1e6  # N/m
K_T = 8e5  # N/m
GAMMA_N = 0.5  # N s/m, absolute
GAMMA_T = 0.5  # N s/m, absolute
MU = 0.5
DENSITY = 2600.0  # kg/m3
DT = 2e-8  # s
G = 9.81
D_MIN = 600e-6  # m
SKIN = D_MIN / 10  # agglo's default Verlet skin
SIGMA_C = 46.4e3  # Pa (Fig. 3)
VISCOSITY = 1.0  # Pa s


def ensure_peers():
    missing = [p for p, exe in (("lammps", "lmp"), ("liggghts", "liggghts")) if not shutil.which(exe)]
    if not missing:
        return
    if os.geteuid() != 0:
        sys.exit(f"{', '.join(missing)} not installed and this is not root: apt-get install {' '.join(missing)}")
    print(f"installing {' '.join(missing)} (Debian packages)", file=sys.stderr)
    env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
    if subprocess.run(["apt-get", "install", "-y", "-q", *missing], env=env).returncode != 0:
        subprocess.run(["apt-get", "update", "-q"], env=env, check=True)
        subprocess.run(["apt-get", "install", "-y", "-q", *missing], env=env, check=True)


def read_csv(path):
    rows = []
    with open(path) as f:
        header = f.readline().strip().split(",")
        col = {name: i for i, name in enumerate(header)}
        for line in f:
            v = line.strip().split(",")
            rows.append((int(v[col["id"]]), *(float(v[col[c]]) for c in "xyzd")))
    return rows


REPORT = """
compute ke all ke
compute rke all erotate/sphere
variable ke equal c_ke+c_rke
variable vz equal vcm(all,z)
variable zc equal xcm(all,z)
thermo_style custom step atoms v_ke v_vz
thermo {every}
run {steps}
print "AGGLO_PEER ke ${{ke}} vz ${{vz}} z ${{zc}}"
"""

LAMMPS_DRY = """
units si
atom_style sphere
atom_modify map array
boundary m m m
newton off
comm_modify vel yes
read_data {data}
neighbor {skin} bin
neigh_modify delay 0 every 1 check yes
pair_style granular
pair_coeff * * hooke {kn} {gn} tangential linear_history {kt} {xgt} {mu} damping velocity
fix wall all wall/gran granular hooke {kn} {gn} tangential linear_history {kt} {xgt} {mu} damping velocity zplane 0.0 NULL
fix grav all gravity {g} vector 0 0 -1
fix integ all nve/sphere
timestep {dt}
velocity all set 0 0 -{v}
"""

LIGGGHTS_COMMON = """
units si
atom_style granular
atom_modify map array
boundary m m m
newton off
communicate single vel yes
read_data {data}
neighbor {skin} bin
neigh_modify delay 0
fix m1 all property/global kn peratomtypepair 1 {kn}
fix m2 all property/global kt peratomtypepair 1 {kt}
fix m3 all property/global gamman_abs peratomtypepair 1 {gn}
fix m4 all property/global gammat_abs peratomtypepair 1 {gt}
fix m5 all property/global coefficientFriction peratomtypepair 1 {mu}
fix m6 all property/global youngsModulus peratomtype 1e7
fix m7 all property/global poissonsRatio peratomtype 0.3
"""

# The same plane, gravity and integration for both; the pair style differs.
LIGGGHTS_MOTION = """
pair_coeff * *
fix wall all wall/gran model hooke/stiffness tangential history primitive type 1 zplane 0.0 absolute_damping on
fix grav all gravity {g} vector 0 0 -1
fix integ all nve/sphere
timestep {dt}
velocity all set 0 0 -{v}
"""

LIGGGHTS_DRY = LIGGGHTS_COMMON + """
pair_style gran model hooke/stiffness tangential history absolute_damping on
""" + LIGGGHTS_MOTION

LIGGGHTS_WET = LIGGGHTS_COMMON + """
fix c1 all property/global minSeparationDistanceRatio scalar 1.01
fix c2 all property/global maxSeparationDistanceRatio scalar {max_sep}
fix c3 all property/global surfaceLiquidContentInitial scalar {liquid}
fix c4 all property/global surfaceTension scalar {gamma}
fix c5 all property/global fluidViscosity scalar {eta}
fix c6 all property/global contactAngle peratomtype 0.0
pair_style gran model hooke/stiffness tangential history cohesion easo/capillary/viscous absolute_damping on
""" + LIGGGHTS_MOTION

def run_peer(exe, script, ranks, work, name):
    inp = work / f"{name}.in"
    inp.write_text(script)
    cmd = [exe, "-in", str(inp), "-log", str(work / f"{name}.log"), "-echo", "none", "-screen", "none"]
    if ranks > 1:
        cmd = ["mpirun", "--allow-run-as-root", "--oversubscribe", "-np", str(ranks), "--bind-to", "core", *cmd]
    env = dict(os.environ, OMP_NUM_THREADS="1", OMPI_MCA_btl_vader_single_copy_mechanism="none")
    t = time.perf_counter()
    p = subprocess.run(cmd, cwd=work, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t
    log = (work / f"{name}.log").read_text() if (work / f"{name}.log").exists() else ""
    if p.returncode != 0 or "AGGLO_PEER" not in log:
        tail = "\n".join((log + p.stdout + p.stderr).splitlines()[-25:])
        raise RuntimeError(f"{name} failed (exit {p.returncode}):\n{tail}")
    loop = re.search(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms", log)
    peer = re.search(r"AGGLO_PEER ke (\S+) vz (\S+) z (\S+)", log)
    return {
        "loop_s": float(loop.group(1)),
        "wall_s": wall,
        "ranks": int(loop.group(2)),
        "steps": int(loop.group(3)),
        "n_particles": int(loop.group(4)),
        "kinetic_energy_j": float(peer.group(1)),
        "com_vz_m_s": float(peer.group(2)),
        "com_z_m": float(peer.group(3)),
    }


def run_peers(source, work, fmt, t, wet, only, keep):
    peers = []
    if not wet and "lammps" in only:
        peers.append(("lammps", "lmp", LAMMPS_DRY))
    if "liggghts" in only:
        peers.append(("liggghts", "liggghts", LIGGGHTS_WET if wet else LIGGGHTS_DRY))
    for code, exe, template in peers:
        name = f"{code}-{'wet' if wet else 'dry'}-{t}"
        try:
            p = run_peer(exe, (template + REPORT).format(**fmt), t, work, name)
        except RuntimeError as e:
            print(f"{source} {name}: {e}", file=sys.stderr)
            continue
        p["particle_steps_per_s"] = p["n_particles"] * p["steps"] / p["loop_s"]
        keep((code, t, wet), dict(p, source=source, code=code, threads=t, wet=wet))


AGGLO_ARGS = []  # more arguments of `agglo bench` (--agglo-args)


def agglo_bench(agglo, source, threads, steps, dry, placed, data=None):
    cmd = [agglo, "--threads", str(threads), "bench", "--steps", str(steps), "--json", *AGGLO_ARGS]
    if source.endswith(".csv"):
        cmd += ["--agglomerate-csv", source]
    else:
        pipeline, case = source.rsplit(":", 1)
        cmd += ["--pipeline", pipeline, "--case", case]
    if dry:
        cmd.append("--dry")
    if placed is not None:
        cmd += ["--write-csv", str(placed)]
    if data is not None:
        cmd += ["--write-lammps-data", str(data)]
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{p.stderr}")
    return json.loads(p.stdout)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("sources", nargs="+")
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--threads", default="1,2")
    ap.add_argument("--agglo", default=os.environ.get("AGGLO", "target/release/agglo"))
    ap.add_argument("--out", default="/tmp/agglo-peers/results.json")
    ap.add_argument("--only", default="agglo,lammps,liggghts", help="codes to run")
    ap.add_argument("--agglo-args", default="",
                    help="more arguments of agglo bench, e.g. '--particle-order morton --store DIR'")
    ap.add_argument("--repeat", type=int, default=2,
                    help="runs of each measurement, interleaved; the fastest is kept (the host is shared)")
    args = ap.parse_args()
    AGGLO_ARGS.extend(args.agglo_args.split())
    ensure_peers()
    threads = [int(t) for t in args.threads.split(",")]
    only = set(args.only.split(","))
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    results = []

    def record(r):
        results.append(r)
        out.write_text(json.dumps(results, indent=1))
        print(
            f"{r['source']:<28} {r['code']:<9} {'wet' if r['wet'] else 'dry'} {r['threads']}c "
            f"{r['n_particles']:>6} particles  {r['particle_steps_per_s']:.3e} particle-steps/s  "
            f"E_k {r['kinetic_energy_j']:.5e} J  v_z {r['com_vz_m_s']:.5f} m/s",
            flush=True,
        )

    for source in args.sources:
        work = out.parent / re.sub(r"[^A-Za-z0-9_.-]", "_", source)
        work.mkdir(parents=True, exist_ok=True)
        placed = work / "placed.csv"
        # agglo writes the data file the peers read (the same particles, full precision).
        first = agglo_bench(args.agglo, source, 1, 1, True, placed, work / "agglomerate.data")
        v = first["v_start_m_s"]
        rows = read_csv(placed)
        n = len(rows)
        mean_d = sum(r[4] for r in rows) / n
        # LIGGGHTS wet: bridges on contact with the paper's surface tension gamma = sigma_c <d>; the liquid
        # per particle (in % of its volume) that gives a rupture distance near agglo's 0.05 d_min for
        # two particles of <d> (Lian: dist0 = Vbond^(1/3), Vbond = 0.05 (V_i + V_j)).
        v_bond = (0.05 * D_MIN) ** 3
        liquid_pct = 100 * v_bond / (0.1 * math.pi / 6 * mean_d**3)
        fmt = dict(
            data="agglomerate.data", skin=SKIN, kn=K_N, kt=K_T, gn=GAMMA_N, gt=GAMMA_T,
            xgt=GAMMA_T / GAMMA_N, mu=MU, g=G, dt=DT, v=repr(v), steps=args.steps,
            every=args.steps, max_sep=1.05, liquid=liquid_pct, gamma=SIGMA_C * mean_d, eta=VISCOSITY,
        )
        best = {}

        def keep(key, r):
            if key not in best or r["particle_steps_per_s"] > best[key]["particle_steps_per_s"]:
                best[key] = r

        for rep in range(args.repeat):
            for t in threads:
                for wet in (False, True):
                    if "agglo" in only:
                        r = agglo_bench(args.agglo, source, t, args.steps, not wet, None)
                        keep(("agglo", t, wet), dict(r, source=source, code="agglo", threads=t, wet=wet))
                    run_peers(source, work, fmt, t, wet, only, keep)
        for key in sorted(best, key=lambda k: (k[1], k[2], k[0] != "agglo", k[0])):
            record(best[key])

    print("\nratios (agglo particle-steps/s over the peer's, same cores):")
    for source in args.sources:
        for t in threads:
            for wet in (False, True):
                mine = [r for r in results if r["source"] == source and r["code"] == "agglo"
                        and r["threads"] == t and r["wet"] == wet]
                if not mine:
                    continue
                a = mine[0]
                for r in results:
                    if r["source"] == source and r["code"] != "agglo" and r["threads"] == t and r["wet"] == wet:
                        ratio = a["particle_steps_per_s"] / r["particle_steps_per_s"]
                        dke = a["kinetic_energy_j"] / r["kinetic_energy_j"] - 1
                        dvz = a["com_vz_m_s"] / r["com_vz_m_s"] - 1
                        print(f"  {source:<28} {'wet' if wet else 'dry'} {t} core(s)  agglo/{r['code']:<9} "
                              f"{ratio:6.2f}x   final E_k {100 * dke:+.2f} %, v_z {100 * dvz:+.2f} %")


if __name__ == "__main__":
    main()
