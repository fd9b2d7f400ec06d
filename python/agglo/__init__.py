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

__all__ = ["DEFAULT_MEASURE", "FRAME_SCHEMA", "Frame", "Run", "open_run", "read_frames", "frame_of"]

#: The reading of σ_t of the time series and of every figure but the readings' own (`measure` column).
DEFAULT_MEASURE = "sigma_t_net_pull_pa"

#: The protobuf message of the raw frames (`/agglo/frame`); its descriptor travels in every recording.
FRAME_SCHEMA = "agglo.Frame"

PAIR = np.dtype([("i", "<u4"), ("j", "<u4"), ("tension_n", "<f4")])
PLANE = np.dtype([("particle", "<u4"), ("force_n", "<f4", (3,))])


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


def _pairs(i, j, tension_n) -> np.ndarray:
    out = np.empty(len(i), PAIR)
    out["i"], out["j"], out["tension_n"] = i, j, tension_n
    return out


def frame_of(message) -> Frame:
    """The frame of a decoded `agglo.Frame` message (what `mcap_protobuf`'s decoder gives)."""
    f32 = lambda v: np.asarray(v, dtype="<f4")  # noqa: E731
    plane = np.empty(len(message.plane_particle), PLANE)
    plane["particle"] = message.plane_particle
    plane["force_n"] = f32(message.plane_force_n).reshape(-1, 3)
    return Frame(
        step=int(message.step),
        t_s=float(message.t_s),
        d_p=float(message.d_p),
        pos_m=f32(message.pos_m).reshape(-1, 3),
        radius_m=f32(message.radius_m),
        vel_m_s=f32(message.vel_m_s).reshape(-1, 3),
        bridges=_pairs(message.bridge_i, message.bridge_j, message.bridge_tension_n),
        compressive_contacts=_pairs(
            message.compressive_i, message.compressive_j, message.compressive_tension_n
        ),
        plane_contacts=plane,
    )


def read_frames(path) -> list[Frame]:
    """Every frame of an impact's MCAP recording, in time order, decoded by the protobuf descriptor
    the file carries (no layout of agglo's own)."""
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        out = []
        for _, channel, _, message in reader.iter_decoded_messages(
            topics=["/agglo/frame"], log_time_order=True
        ):
            if channel.message_encoding != "protobuf":
                raise ValueError(
                    f"{path}: raw frames of encoding {channel.message_encoding!r}, written by an agglo "
                    "older than its protobuf frames; `agglo export --format vtk` still reads them"
                )
            out.append(frame_of(message))
        return out


class Run:
    """A results folder: what `agglo run` links under data/runs/<name>/ (or `agglo publish` copies)."""

    def __init__(self, path):
        self.path = Path(path)
        if not (self.path / "cases.csv").exists():
            raise FileNotFoundError(
                f"{self.path}: no cases.csv; give a results folder (data/runs/<name>/ after agglo run)"
            )

    def table(self, name: str, measure: str | None = DEFAULT_MEASURE) -> pl.DataFrame:
        """A Parquet table of the analysis (`runs`, `fit`, `collapse`, `timeseries`, `replicates`,
        `fragments`); for those with a `measure` column, the rows of `measure` (None: every reading's)."""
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
