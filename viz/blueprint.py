"""Rerun blueprints (viewer layouts) for agglo's impact recordings.

Builds, with the `rerun.blueprint` API of rerun-sdk 0.36.3, the layouts for application id "agglo":
on the left the 3-D scene under /world (particles coloured by `impact.colour_particles_by`, tensile
liquid bridges, compressive contacts, the impact plane), seen from the side and a little above; on
the right a column of four plots: the stresses σ_t, σ_xx, σ_yy (/stress), the kinetic energy
(/energy), the bridge counts (/bridges) and, for an impact that books it (`impact.budget = true`),
the energy budget (/budget: each stored energy, each mechanism's work and their sum). The time
panel shows the timeline `t` (seconds since first contact), paused at its start.

    pip install rerun-sdk==0.36.3
    python viz/blueprint.py                            # writes viz/agglo_network.rbl
    python viz/blueprint.py --spheres                  # writes viz/agglo_spheres.rbl
    rerun data/runs/quick/case-000.rrd viz/agglo_spheres.rbl   # a recording in that layout

The network layout (viz/agglo_network.rbl, the one every recording embeds as its default) draws
every particle as a dot of NETWORK_DOT_UI_POINTS screen points, whatever its size and the zoom, and
hides the compressive contacts (tick them back on in the blueprint panel), so that the
tensile-bridge network inside the agglomerate shows, as in the paper's Fig. 2(c,d); the screenshots
of viz/screenshot.sh are taken in it. `--spheres` (viz/agglo_spheres.rbl) draws the particles at
their own radius, with the compressive contacts.

The camera is set for the quick pipeline's agglomerate (2,000 spheres, ≈12 mm across, centred
near (8.8, 8.8, 6.7) mm above the plane z = 0); for another scene, double-click the 3-D view
to reset the eye to the scene's bounds.
"""

from __future__ import annotations

import argparse

import rerun as rr
import rerun.blueprint as rrb

APP_ID = "agglo"
# In metres: the camera orbits the lower part of the agglomerate, where it meets the plane,
# from 25 mm away on the −y side, a little to +x and 6 mm higher.
LOOK_AT = (0.0088, 0.0088, 0.004)
EYE = (0.0188, -0.0132, 0.010)
# The particles' radius in the network layout, in screen points (not metres: a dot stays a dot for
# any particle size and zoom).
NETWORK_DOT_UI_POINTS = 1.5


def build(spheres: bool = False) -> rrb.Blueprint:
    """The agglo layout: the 3-D view beside a column of four time series; the particles as dots
    and the compressive contacts hidden (the network layout), or the particles at their own size."""
    overrides = {}
    if not spheres:
        overrides["/world/particles"] = rr.Points3D.from_fields(
            radii=rr.components.Radius.ui_points(NETWORK_DOT_UI_POINTS)
        )
        overrides["/world/contacts/compressive"] = rrb.EntityBehavior(visible=False)
    scene = rrb.Spatial3DView(
        name="Agglomerate",
        origin="/world",
        contents=[
            "+ $origin/particles",
            "+ $origin/bridges/tensile",
            "+ $origin/contacts/compressive",
            "+ $origin/plane",
        ],
        eye_controls=rrb.EyeControls3D(
            kind=rrb.Eye3DKind.Orbital, position=EYE, look_target=LOOK_AT, eye_up=(0.0, 0.0, 1.0)
        ),
        overrides=overrides,
    )
    # No legends over the plots: the recording names and colours each series (hover a line for its
    # name) and the titles say which colour is which.
    def plot(name: str, origin: str) -> rrb.TimeSeriesView:
        return rrb.TimeSeriesView(
            name=name, origin=origin, plot_legend=rrb.PlotLegend(visible=False)
        )

    plots = rrb.Vertical(
        plot("Stress (Pa): σ_t orange, σ_xx blue, σ_yy green", "/stress"),
        plot("Kinetic energy (J)", "/energy"),
        plot("Liquid bridges: all grey, pulling orange", "/bridges"),
        plot("Energy budget (J): stored blues, dissipated oranges, their sum white", "/budget"),
    )
    return rrb.Blueprint(
        rrb.Horizontal(scene, plots, column_shares=[3, 2]),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(state="collapsed", timeline="t", play_state="paused"),
        auto_views=False,
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "path",
        nargs="?",
        help="the .rbl to write (default viz/agglo_network.rbl, or viz/agglo_spheres.rbl)",
    )
    parser.add_argument(
        "--spheres",
        action="store_true",
        help="the particles at their own size, compressive contacts shown",
    )
    args = parser.parse_args()
    path = args.path or ("viz/agglo_spheres.rbl" if args.spheres else "viz/agglo_network.rbl")
    build(args.spheres).save(APP_ID, path)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
