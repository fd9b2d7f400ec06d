"""Fig. 2's view of an impact in ParaView: the particles as spheres, the tensile bridges as tubes whose
radius and colour grow with their tension, the plane below.

    agglo export pipelines/quick.toml 6 --format vtk --out export/case-6
    pvpython viz/paraview/fig2.py export/case-6/impact.pvd --time -1 --out fig2.png

(`--time -1`: the last frame; `--time T`: the frame nearest T seconds after first contact.) Without a
display, run it under `xvfb-run -a pvpython ...` or with `pvpython --force-offscreen-rendering`. In
the ParaView GUI, the same by hand: open impact.pvd; on part `particles` a Glyph filter (Sphere, scale
array radius_m, factor 2); on part `bridges` a Threshold (tension_n > 0), Extract Surface, then a Tube
filter (vary radius by tension_n); colour the tubes by tension_n.
"""
import argparse

import xml.etree.ElementTree as ET
from pathlib import Path

from paraview.simple import (
    Clip,
    ColorBy,
    ExtractSurface,
    GetActiveViewOrCreate,
    Glyph,
    Render,
    ResetCamera,
    SaveScreenshot,
    Show,
    Threshold,
    Tube,
    XMLPolyDataReader,
)

p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
p.add_argument("pvd")
p.add_argument("--time", type=float, default=-1.0)
p.add_argument("--out", default="fig2.png")
p.add_argument("--size", type=int, nargs=2, default=[1200, 800])
p.add_argument(
    "--slab", type=float, default=4.0,
    help="keep a vertical slab this many mean diameters thick through the centre (0: everything)",
)
a = p.parse_args()

# The collection's files by time step and part name.
pvd = Path(a.pvd)
files = {}
for ds in ET.parse(pvd).getroot().iter("DataSet"):
    files.setdefault(float(ds.get("timestep")), {})[ds.get("name")] = str(pvd.parent / ds.get("file"))
times = sorted(files)
t = times[-1] if a.time < 0 else min(times, key=lambda x: abs(x - a.time))


def part(name):
    return XMLPolyDataReader(FileName=[files[t][name]])


view = GetActiveViewOrCreate("RenderView")
view.ViewSize = a.size
view.Background = [1, 1, 1]
try:
    view.UseColorPaletteForBackground = 0
except AttributeError:
    pass

def slab(source, half, y):
    """The part of `source` with |y - y0| < half (two plane clips; nothing clipped for half <= 0)."""
    if half <= 0:
        return source
    below = Clip(Input=source, ClipType="Plane")
    below.ClipType.Origin, below.ClipType.Normal = [0, y + half, 0], [0, 1, 0]
    above = Clip(Input=below, ClipType="Plane")
    above.ClipType.Origin, above.ClipType.Normal = [0, y - half, 0], [0, -1, 0]
    for c in (below, above):
        c.Crinkleclip = 1  # whole cells, not cut ones
    return above


source = part("particles")
source.UpdatePipeline()
(_, _, y0, y1, _, _) = source.GetDataInformation().GetBounds()
radii = source.PointData["radius_m"].GetRange()
half = 0.5 * a.slab * (radii[0] + radii[1])
particles = Glyph(Input=source, GlyphType="Sphere")
particles.ScaleArray = ["POINTS", "radius_m"]
particles.ScaleFactor = 2.0
particles.GlyphMode = "All Points"
shown = Show(slab(particles, half, 0.5 * (y0 + y1)), view)
shown.DiffuseColor = [0.75, 0.8, 0.9]
shown.Opacity = 0.1
shown.ColorArrayName = ["POINTS", ""]

tensile = Threshold(Input=part("bridges"), Scalars=["CELLS", "tension_n"])
try:
    tensile.LowerThreshold, tensile.UpperThreshold = 0.0, 1e30
except AttributeError:
    tensile.ThresholdRange = [0.0, 1e30]
tubes = Tube(Input=ExtractSurface(Input=slab(tensile, half, 0.5 * (y0 + y1))))
tubes.Radius = 2.5e-5
tubes.VaryRadius = "By Scalar"
tubes.RadiusFactor = 6.0
lines = Show(tubes, view)
ColorBy(lines, ("CELLS", "tension_n"))
lut = lines.LookupTable
lut.ApplyPreset("Inferno (matplotlib)", True)
lut.InvertTransferFunction()  # weak bridges pale, strong ones dark

plane = Show(part("plane"), view)
plane.ColorArrayName = ["POINTS", ""]
plane.DiffuseColor = [0.6, 0.6, 0.6]

view.CameraPosition = [0, -1, 0]
view.CameraViewUp = [0, 0, 1]
ResetCamera(view)
view.CameraParallelProjection = 0
camera = view.GetActiveCamera()
camera.Dolly(1.3)
# The eye a little above the plane: the plane is a thin strip under the agglomerate.
x, y, _ = camera.GetPosition()
camera.SetPosition(x, y, 0.15 * camera.GetFocalPoint()[2])
Render(view)
SaveScreenshot(a.out, view, ImageResolution=a.size)
print(f"wrote {a.out} (t = {t:.3e} s)")
