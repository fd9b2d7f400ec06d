#!/usr/bin/env python3
"""σ_t against D_p at 4,000 and 31,470 particles, same cases (REPRODUCTION.md, "The particle count").

Reads only the committed tables of data/results/vo2021/ (Python Polars, matplotlib):

    python3 viz/size_effect.py [--results data/results/vo2021] [--out data/results/vo2021/size_effect.png]
"""

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import polars as pl  # noqa: E402


def curves(study: Path) -> dict:
    # The default reading of σ_t (a study with every reading has the others' rows too).
    runs = pl.read_parquet(study / "runs.parquet").filter(pl.col("measure") == "sigma_t_net_pull_pa")
    ts = pl.read_parquet(study / "timeseries.parquet")
    out = {}
    for row in runs.iter_rows(named=True):
        if abs(row["sigma_c_pa"] - 46.4e3) > 1 or row["viscosity_pa_s"] != 1.0:
            continue
        c = ts.filter((pl.col("case_id") == row["case_id"]) & (pl.col("d_p") >= 0)).sort("t_s")
        out[row["v0_m_s"]] = (c["d_p"].to_list(), (c["sigma_t_pa"] / 1e3).to_list(), row["n_particles"])
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--results", default="data/results/vo2021")
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    results = Path(args.results)
    reduced = curves(results / "vo2021_reduced")
    full = curves(results / "vo2021_full_subset")
    fig, ax = plt.subplots(figsize=(7, 4.5))
    colours = plt.cm.viridis
    shared = sorted(set(reduced) & set(full))
    for k, v0 in enumerate(shared):
        c = colours(k / max(1, len(shared) - 1))
        for data, style, size in ((reduced, "--", "4,000"), (full, "-", "31,470")):
            d_p, sigma, n = data[v0]
            ax.plot(d_p, sigma, style, color=c, label=f"v0 = {v0:g} m/s, {n:,} particles")
    ax.set_xlabel("D_p = v0 t / <d>")
    ax.set_ylabel("σ_t (kPa)")
    ax.set_title("σ_c = 46.4 kPa, η = 1 Pa s: reduced (dashed) and paper size (solid)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    out = Path(args.out) if args.out else results / "size_effect.png"
    fig.savefig(out, dpi=120)
    print(out)


if __name__ == "__main__":
    main()
