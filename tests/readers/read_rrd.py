"""Reads an agglo impact recording (.rrd), or a blueprint (.rbl), with the official Python reader of the
pinned rerun-sdk (`rerun.experimental.RrdReader`) and prints what it found as JSON: the store's kind
and application id, per entity the rows logged on the timelines and the static ones, whether it has
static data and its timelines, and per frame
(sequence timeline `frame`) the other timelines, the sizes of the logged batches, some scalars, every
scalar under /budget/ and the particles' distinct colours (RGBA as integers); for each blueprint, its
views and what its 3-D view shows (the entity query, the overrides per entity).
Used by tests/recording.rs."""

import json
import sys

import pyarrow.compute as pc
from rerun.experimental import RrdReader

# Batch sizes reported per frame: entity -> (column, key in the output).
SIZES = {
    "/world/particles": ("Points3D:positions", "particles"),
    "/world/bridges/tensile": ("LineStrips3D:strips", "tensile"),
    "/world/contacts/compressive": ("LineStrips3D:strips", "compressive"),
}
# Scalars reported per frame: entity -> key in the output.
SCALARS = {
    "/stress/sigma_t_pa": "sigma_t_pa",
    "/bridges/tensile": "tensile_scalar",
    "/bridges/count": "bridges",
}


def layout(reader, store):
    """The views of a blueprint; and of its 3-D view, the entity query and the overrides per entity
    (component → value, e.g. `Points3D:radii`, `EntityBehavior:visible`)."""
    views, contents, overrides = {}, {}, {}
    for chunk in reader.stream(store=store):
        path = chunk.entity_path
        rb = chunk.to_record_batch()
        values = {n: rb.column(n)[rb.num_rows - 1].as_py() for n in rb.schema.names if ":" in n}
        parts = path.split("/")
        if path.startswith("/view/") and len(parts) == 3:
            views.setdefault(parts[2], {}).update(values)
        elif path.startswith("/view/") and len(parts) == 4 and parts[3] == "ViewContents":
            contents[parts[2]] = values.get("ViewContents:query")
        elif "/ViewContents/overrides/" in path:
            entity = path.split("/ViewContents/overrides", 1)[1].split("/visualizers", 1)[0]
            for name, value in values.items():
                if not name.startswith(("ActiveVisualizers:", "VisualizerInstruction:")):
                    overrides.setdefault(parts[2], {}).setdefault(entity, {})[name] = value
    scene = [v for v, fields in views.items() if fields.get("ViewBlueprint:class_identifier") == ["3D"]]
    out = {"views": len(views)}
    if len(scene) == 1:
        out["scene"] = {"contents": contents.get(scene[0]), "overrides": overrides.get(scene[0], {})}
    return out


def main(path):
    reader = RrdReader(path)
    recordings, blueprints = reader.recordings(), reader.blueprints()
    # A recording (with the blueprint it embeds), or a blueprint file alone.
    assert len(recordings) == 1 or (not recordings and len(blueprints) == 1), (recordings, blueprints)
    (store,) = recordings or blueprints
    out = {
        "kind": "recording" if recordings else "blueprint",
        "application_id": store.application_id,
        "recording_id": store.recording_id,
        "blueprints": [
            {"application_id": b.application_id, "recording_id": b.recording_id} for b in blueprints
        ],
    }
    entities, frames = {}, {}
    for chunk in reader.stream(store=store):
        e = entities.setdefault(
            chunk.entity_path, {"rows": 0, "static_rows": 0, "static": False, "timelines": []}
        )
        e["static"] |= chunk.is_static
        e["static_rows" if chunk.is_static else "rows"] += chunk.num_rows
        e["timelines"] = sorted(set(e["timelines"]) | set(chunk.timeline_names))
        if chunk.entity_path == "/__properties":
            rb = chunk.to_record_batch()
            for name in rb.schema.names:
                if name.endswith(":name"):
                    # A batch of one name.
                    (out["recording_name"],) = rb.column(name)[0].as_py()
        if chunk.is_static or "frame" not in chunk.timeline_names:
            continue
        rb = chunk.to_record_batch()
        cols = {name: rb.column(name) for name in rb.schema.names}
        for row in range(rb.num_rows):
            k = cols["frame"][row].as_py()
            f = frames.setdefault(k, {"frame": k})
            f["t_ns"] = cols["t"].cast("int64")[row].as_py()
            f["d_p_e4"] = cols["D_p×1e4"][row].as_py()
            if chunk.entity_path in SIZES:
                column, key = SIZES[chunk.entity_path]
                # Each row holds one batch: a list of points, or of strips.
                f[key] = pc.list_value_length(cols[column])[row].as_py()
            if "tension_n" in cols:
                f["tension_sum_n"] = sum(cols["tension_n"][row].as_py())
                f["tension_count"] = len(cols["tension_n"][row].as_py())
            if chunk.entity_path in SCALARS:
                (value,) = cols["Scalars:scalars"][row].as_py()
                f[SCALARS[chunk.entity_path]] = value
            if chunk.entity_path.startswith("/budget/"):
                (value,) = cols["Scalars:scalars"][row].as_py()
                f.setdefault("budget", {})[chunk.entity_path[len("/budget/") :]] = value
            if chunk.entity_path == "/world/particles" and "Points3D:colors" in cols:
                f["colours"] = sorted(set(cols["Points3D:colors"][row].as_py()))
    out["entities"] = entities
    # The layout's views (`/view/<id>`) in each blueprint the file embeds (or the blueprint file's
    # own), and what the 3-D view shows.
    for b, store in zip(out["blueprints"], blueprints):
        b.update(layout(reader, store))
    if not recordings:
        out.update(layout(reader, store))
    out["frames"] = [frames[k] for k in sorted(frames)]
    json.dump(out, sys.stdout)


if __name__ == "__main__":
    main(sys.argv[1])
