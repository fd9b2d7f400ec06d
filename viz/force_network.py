"""The tensile-force network of an impact, as in Fig. 2(c,d) of Vo (2021), from an agglo recording.

    python viz/force_network.py data/runs/quick/case-000.mcap --out viz/force_network.png

Reads the raw frames (`/agglo/frame`, layout in the channel's metadata) and draws two of them, side by
side: early in the impact and during deformation (by default at D_p = 0.05 and at the last frame). Each
panel is the agglomerate seen from the side (x horizontal, z up): particles as grey discs, and every
bridge that pulls as a line between the two centres, its width proportional to the force and its colour
by force. Needs the repository's `agglo` package and `matplotlib` (pip install ./python matplotlib).
"""

import argparse

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402

import agglo  # noqa: E402  (pip install ./python)


def panel(ax, frame, f_max):
    pos, d_p, t_s = frame.pos_m, frame.d_p, frame.t_s
    for x, z, r in zip(pos[:, 0], pos[:, 2], frame.radius_m):
        ax.add_patch(plt.Circle((x * 1e3, z * 1e3), r * 1e3, color="0.85", lw=0))
    pulling = frame.bridges[frame.bridges["tension_n"] > 0]
    segments = np.stack([pos[pulling["i"]][:, [0, 2]], pos[pulling["j"]][:, [0, 2]]], axis=1) * 1e3
    force = pulling["tension_n"] / f_max
    lines = LineCollection(segments, linewidths=0.3 + 3.0 * force, cmap="inferno_r", array=force)
    lines.set_clim(0, 1)
    ax.add_collection(lines)
    ax.axhline(0, color="k", lw=1)
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("z [mm]")
    ax.set_title(f"D_p = {d_p:.3f}, t = {t_s * 1e6:.1f} µs\n{len(pulling)} tensile bridges")
    return lines


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("mcap", help="an impact recording (impact.mcap or data/runs/<name>/case-NNN.mcap)")
    p.add_argument("--early", type=float, default=0.05, help="D_p of the first panel")
    p.add_argument("--late", type=float, default=None, help="D_p of the second panel (default: last)")
    p.add_argument("--out", default="force_network.png")
    a = p.parse_args()
    all_frames = agglo.read_frames(a.mcap)
    early = min(all_frames, key=lambda fr: abs(fr.d_p - a.early))
    late = all_frames[-1] if a.late is None else min(all_frames, key=lambda fr: abs(fr.d_p - a.late))
    f_max = max(float(fr.bridges["tension_n"].max(initial=0)) for fr in (early, late))
    fig, axes = plt.subplots(1, 2, figsize=(12, 5.5), sharey=True)
    for ax, fr in zip(axes, (early, late)):
        lines = panel(ax, fr, f_max)
    fig.colorbar(lines, ax=axes, label=f"tensile force / {f_max:.2e} N", shrink=0.8)
    fig.savefig(a.out, dpi=90, bbox_inches="tight")
    print(a.out)


if __name__ == "__main__":
    main()
