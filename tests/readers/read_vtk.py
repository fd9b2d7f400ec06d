"""Reads an `agglo export --format vtk` collection with VTK's own readers; prints JSON.

Usage: read_vtk.py DIR/impact.pvd
For each time step of the collection: its time, and per part the points, cells, and the data arrays
(name -> [components, tuples, first value, sum]).
"""
import json
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

from vtkmodules.vtkIOXML import vtkXMLPolyDataReader


def arrays(data):
    out = {}
    for k in range(data.GetNumberOfArrays()):
        a = data.GetArray(k)
        n, c = a.GetNumberOfTuples(), a.GetNumberOfComponents()
        values = [a.GetComponent(t, j) for t in range(n) for j in range(c)]
        out[a.GetName()] = [c, n, values[0] if values else None, sum(values)]
    return out


pvd = Path(sys.argv[1])
steps = {}
for ds in ET.parse(pvd).getroot().iter("DataSet"):
    reader = vtkXMLPolyDataReader()
    reader.SetFileName(str(pvd.parent / ds.get("file")))
    reader.Update()
    if reader.GetErrorCode() != 0:
        sys.exit(f"{ds.get('file')}: VTK error {reader.GetErrorCode()}")
    poly = reader.GetOutput()
    step = steps.setdefault(ds.get("timestep"), {})
    pts = poly.GetPoints()
    step[ds.get("name")] = {
        "points": poly.GetNumberOfPoints(),
        "verts": poly.GetNumberOfVerts(),
        "lines": poly.GetNumberOfLines(),
        "polys": poly.GetNumberOfPolys(),
        "first_point": list(pts.GetPoint(0)) if pts is not None and pts.GetNumberOfPoints() else None,
        "point_data": arrays(poly.GetPointData()),
        "cell_data": arrays(poly.GetCellData()),
        "active_scalars": poly.GetPointData().GetScalars().GetName()
        if poly.GetPointData().GetScalars() is not None
        else None,
    }
print(json.dumps([{"t_s": float(t), "parts": parts} for t, parts in steps.items()]))
