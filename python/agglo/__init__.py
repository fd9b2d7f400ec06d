"""Read agglo's results: a run's tables (Polars), its artefacts' manifests (dicts), and each impact's
frames (numpy arrays) from its MCAP recording.

    run = agglo.open_run("data/runs/quick")
    run.runs, run.fit, run.timeseries, run.cases, run.manifest(3, "impact"), run.frames(3)
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import polars as pl

__all__ = ["DEFAULT_MEASURE", "FRAME_LAYOUT", "Frame", "Run", "open_run", "read_frames", "decode_frame"]

#: The reading of σ_t of the time series and of every figure but the readings' own (`measure` column).
DEFAULT_MEASURE = "sigma_t_net_pull_pa"

#: The binary layout of an `/agglo/frame` message (little-endian), as agglo writes it.
FRAME_LAYOUT = (
    "magic b'AGF1'; u64 step; f64 t_s; f64 d_p; u32 n_particles, n_bridges, n_compressive, n_plane; "
    "f32 pos_m[n_particles][3]; f32 radius_m[n_particles]; f32 vel_m_s[n_particles][3]; "
    "(u32 i, u32 j, f32 tension_n)[n_bridges]; (u32 i, u32 j, f32 tension_n)[n_compressive]; "
    "(u32 particle, f32 force_n[3])[n_plane]"
)

PAIR = np.dtype([("i", "<u4"), ("j", "<u4"), ("tension_n", "<f4")])
PLANE = np.dtype([("particle", "<u4"), ("force_n", "<f4", (3,))])
HEADER = np.dtype(
    [("magic", "S4"), ("step", "<u8"), ("t_s", "<f8"), ("d_p", "<f8"), ("counts", "<u4", (4,))]
)


@dataclass
class Frame:
    """One frame of an impact: time since first contact, D_p, and every particle, bridge and contact."""

    step: int
    t_s: float
    d_p: float
    pos_m: np.ndarray  # (n, 3) float32
    radius_m: np.ndarray  # (n,)
    vel_m_s: np.ndarray  # (n, 3)
    bridges: np.ndarray  # PAIR, tension_n > 0 pulling
    compressive_contacts: np.ndarray  # PAIR, tension_n < 0
    plane_contacts: np.ndarray  # PLANE


def decode_frame(data: bytes) -> Frame:
    """A frame from the bytes of an `/agglo/frame` message (FRAME_LAYOUT)."""
    head = np.frombuffer(data, HEADER, 1)[0]
    if head["magic"] != b"AGF1":
        raise ValueError("not an agglo frame (no AGF1 magic)")
    n, nb, nc, npl = (int(c) for c in head["counts"])
    size = HEADER.itemsize + 28 * n + PAIR.itemsize * (nb + nc) + PLANE.itemsize * npl
    if len(data) != size:
        raise ValueError(f"a frame of {n} particles is {size} bytes, this one {len(data)}")
    at = HEADER.itemsize

    def take(dtype, count, shape=None):
        nonlocal at
        a = np.frombuffer(data, dtype, count, at)
        at += a.nbytes
        return a.reshape(shape) if shape else a

    return Frame(
        step=int(head["step"]),
        t_s=float(head["t_s"]),
        d_p=float(head["d_p"]),
        pos_m=take("<f4", 3 * n, (n, 3)),
        radius_m=take("<f4", n),
        vel_m_s=take("<f4", 3 * n, (n, 3)),
        bridges=take(PAIR, nb),
        compressive_contacts=take(PAIR, nc),
        plane_contacts=take(PLANE, npl),
    )


def read_frames(path) -> list[Frame]:
    """Every frame of an impact's MCAP recording, in time order."""
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        return [
            decode_frame(msg.data)
            for _, _, msg in make_reader(f).iter_messages(topics=["/agglo/frame"], log_time_order=True)
        ]


class Run:
    """A results folder: what `agglo run` links under data/runs/<name>/ (or `agglo publish` copies)."""

    def __init__(self, path):
        self.path = Path(path)
        if not (self.path / "cases.csv").exists():
            raise FileNotFoundError(
                f"{self.path}: no cases.csv; give a results folder (data/runs/<name>/ after agglo run)"
            )

    def table(self, name: str, measure: str | None = DEFAULT_MEASURE) -> pl.DataFrame:
        """A Parquet table of the analysis (`runs`, `fit`, `collapse`, `timeseries`, `replicates`);
        for those with a `measure` column, the rows of `measure` (None: every reading's)."""
        df = pl.read_parquet(self.path / f"{name}.parquet")
        if measure is not None and "measure" in df.columns:
            df = df.filter(pl.col("measure") == measure)
        return df

    @property
    def runs(self) -> pl.DataFrame:
        """One row per impact (the default reading of σ_t)."""
        return self.table("runs")

    @property
    def fit(self) -> pl.DataFrame:
        """Eq. 7 fitted at the paper's α and at the best collapse (the default reading)."""
        return self.table("fit")

    @property
    def timeseries(self) -> pl.DataFrame:
        """Every sample of every impact."""
        return self.table("timeseries")

    @property
    def cases(self) -> pl.DataFrame:
        """The cases: number, label, and each stage's key."""
        return pl.read_csv(self.path / "cases.csv")

    def manifest(self, case: int, stage: str = "impact") -> dict:
        """The manifest of a case's artefact of `stage` (what went into its key, the software, the files,
        the stage's summary); `stage="analyze"` for the analysis."""
        folder = self.path / "analysis" if stage == "analyze" else self.path / f"case-{case:03d}" / stage
        with open(folder / "manifest.json") as f:
            return json.load(f)

    def frames(self, case: int) -> list[Frame]:
        """The frames of a case's impact, from its MCAP recording (not kept by a published copy)."""
        path = self.path / f"case-{case:03d}.mcap"
        if not path.exists():
            path = self.path / f"case-{case:03d}" / "impact" / "impact.mcap"
        if not path.exists():
            raise FileNotFoundError(
                f"case {case} has no recording: a published copy keeps only the time series; "
                "agglo run makes it"
            )
        return read_frames(path)


def open_run(path) -> Run:
    """The results folder at `path` (data/runs/<name>/, or data/results/<study>/<name>/)."""
    return Run(path)
