"""Reads a results folder with the repository's `agglo` Python package; prints JSON. Used by
tests/tables.rs: what it reads must be what agglo wrote."""
import json
import sys

import agglo

run = agglo.open_run(sys.argv[1])
case = int(sys.argv[2])
frames = run.frames(case)
out = {
    "runs": run.runs.height,
    "runs_every_reading": run.table("runs", measure=None).height,
    "fit": run.fit.height,
    "timeseries_columns": run.timeseries.columns,
    "cases": run.cases.height,
    "impact_key": run.manifest(case, "impact")["key"],
    "analysis_stage": run.manifest(case, "analyze")["key_inputs"]["stage"],
    "frames": [
        {
            "step": f.step,
            "t_s": f.t_s,
            "n": len(f.pos_m),
            "pos_shape": list(f.pos_m.shape),
            "first_pos": f.pos_m[0].tolist(),
            "bridges": len(f.bridges),
            "tension_sum": float(f.bridges["tension_n"].astype("f8").sum()),
            "contacts": len(f.compressive_contacts),
            "plane": len(f.plane_contacts),
        }
        for f in frames
    ],
}
print(json.dumps(out))
