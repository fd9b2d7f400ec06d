//! An impact's frames as a ParaView time series: one `.pvd` collection whose every time step has four
//! parts, each a VTK XML PolyData file (`.vtp`, ASCII):
//!
//! | part | file | geometry | data |
//! |---|---|---|---|
//! | 0 | `particles_NNNN.vtp` | a vertex per particle centre | point data `id`, `radius_m`, `velocity_m_s` (3), `speed_m_s`, `vz_m_s`, `n_bridges`, `fragment` (0 the heaviest; joined by bridges or compressive contacts); the impact's colour quantity is the active scalar |
//! | 1 | `bridges_NNNN.vtp` | a line per liquid bridge | cell data `tension_n` (total normal force, > 0 pulling) |
//! | 2 | `contacts_NNNN.vtp` | a line per compressive contact | cell data `force_n` (the push, > 0) |
//! | 3 | `plane.vtp` | the square of the plane z = 0 under the agglomerate | none |
//!
//! The timestep of the collection is the time since first contact \[s\]. Fig. 2's view in ParaView:
//! glyphs (spheres scaled by `radius_m`, scale factor 2) on part 0, tubes (radius by `tension_n`) on
//! part 1 (`viz/paraview/fig2.py` does it).

use std::fmt::Write as _;
use std::path::Path;

use crate::record::PairForce;
use crate::record::RawFrame;
use crate::scene::impact::ParticleColour;

/// What [`write()`] wrote.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Written {
    /// The collection (`.pvd`).
    pub collection: std::path::PathBuf,
    /// Files written, the collection included.
    pub files: usize,
}

fn array<T: std::fmt::Display>(
    s: &mut String,
    ty: &str,
    name: &str,
    components: usize,
    values: impl Iterator<Item = T>,
) {
    let _ = write!(
        s,
        "<DataArray type=\"{ty}\" Name=\"{name}\" NumberOfComponents=\"{components}\" format=\"ascii\">"
    );
    for (k, v) in values.enumerate() {
        if k > 0 {
            s.push(' ');
        }
        let _ = write!(s, "{v}");
    }
    s.push_str("</DataArray>\n");
}

fn header(s: &mut String) {
    s.push_str("<?xml version=\"1.0\"?>\n<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n<PolyData>\n");
}

fn footer(s: &mut String) {
    s.push_str("</Piece>\n</PolyData>\n</VTKFile>\n");
}

fn points(s: &mut String, pos: &[[f32; 3]]) {
    s.push_str("<Points>\n");
    array(s, "Float32", "position_m", 3, pos.iter().flatten());
    s.push_str("</Points>\n");
}

/// Cells of `n` points each (vertices: 1, lines: 2) with `connectivity`.
fn cells(s: &mut String, tag: &str, per: usize, connectivity: &[u32]) {
    let _ = writeln!(s, "<{tag}>");
    array(s, "Int64", "connectivity", 1, connectivity.iter());
    let n = connectivity.len() / per;
    array(s, "Int64", "offsets", 1, (1..=n).map(|k| k * per));
    let _ = writeln!(s, "</{tag}>");
}

/// The fragments of `f`: particles joined by a liquid bridge or a compressive contact, numbered by
/// volume (one material: by mass), 0 the heaviest. (A frame holds no contact that pulls without a
/// bridge: such a pair counts as apart.)
fn fragments(f: &RawFrame) -> crate::measure::budget::Fragments {
    let volume: Vec<f64> = f.radius_m.iter().map(|&r| f64::from(r).powi(3)).collect();
    let joined = f.bridges.iter().chain(&f.compressive_contacts);
    crate::measure::budget::fragments_of(&volume, joined.map(|p| (p.i, p.j)))
}

/// The particles of `f` as vertices with their data.
pub fn particles(f: &RawFrame, colour: ParticleColour) -> String {
    let n = f.pos_m.len();
    let mut bridges = vec![0u32; n];
    for b in &f.bridges {
        for p in [b.i, b.j] {
            if let Some(c) = bridges.get_mut(p as usize) {
                *c += 1;
            }
        }
    }
    let active = match colour {
        ParticleColour::Speed => "speed_m_s",
        ParticleColour::VerticalVelocity => "vz_m_s",
        ParticleColour::Bridges => "n_bridges",
        ParticleColour::Fragment => "fragment",
    };
    let fragment = fragments(f).label;
    let mut s = String::new();
    header(&mut s);
    let _ = writeln!(
        s,
        "<Piece NumberOfPoints=\"{n}\" NumberOfVerts=\"{n}\" NumberOfLines=\"0\" NumberOfStrips=\"0\" NumberOfPolys=\"0\">"
    );
    let _ = writeln!(
        s,
        "<PointData Scalars=\"{active}\" Vectors=\"velocity_m_s\">"
    );
    array(&mut s, "UInt32", "id", 1, 0..n as u32);
    array(&mut s, "Float32", "radius_m", 1, f.radius_m.iter());
    array(
        &mut s,
        "Float32",
        "velocity_m_s",
        3,
        f.vel_m_s.iter().flatten(),
    );
    let speed = f
        .vel_m_s
        .iter()
        .map(|v| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt());
    array(&mut s, "Float32", "speed_m_s", 1, speed);
    array(
        &mut s,
        "Float32",
        "vz_m_s",
        1,
        f.vel_m_s.iter().map(|v| v[2]),
    );
    array(&mut s, "UInt32", "n_bridges", 1, bridges.iter());
    array(&mut s, "UInt32", "fragment", 1, fragment.iter());
    s.push_str("</PointData>\n");
    points(&mut s, &f.pos_m);
    let ids: Vec<u32> = (0..n as u32).collect();
    cells(&mut s, "Verts", 1, &ids);
    footer(&mut s);
    s
}

/// `pairs` as lines between the particle centres of `f`, with the cell data `name` = `value(pair)`.
pub fn lines(
    f: &RawFrame,
    pairs: &[PairForce],
    name: &str,
    value: impl Fn(&PairForce) -> f32,
) -> String {
    let (n, m) = (f.pos_m.len(), pairs.len());
    let mut s = String::new();
    header(&mut s);
    let _ = writeln!(
        s,
        "<Piece NumberOfPoints=\"{n}\" NumberOfVerts=\"0\" NumberOfLines=\"{m}\" NumberOfStrips=\"0\" NumberOfPolys=\"0\">"
    );
    let _ = writeln!(s, "<CellData Scalars=\"{name}\">");
    array(&mut s, "Float32", name, 1, pairs.iter().map(value));
    s.push_str("</CellData>\n");
    points(&mut s, &f.pos_m);
    let ends: Vec<u32> = pairs.iter().flat_map(|p| [p.i, p.j]).collect();
    cells(&mut s, "Lines", 2, &ends);
    footer(&mut s);
    s
}

/// The square patch of the plane z = 0 centred at `(cx, cy)` with half side `h`.
pub fn plane(cx: f32, cy: f32, h: f32) -> String {
    let mut s = String::new();
    header(&mut s);
    s.push_str("<Piece NumberOfPoints=\"4\" NumberOfVerts=\"0\" NumberOfLines=\"0\" NumberOfStrips=\"0\" NumberOfPolys=\"1\">\n");
    let corners = [
        [cx - h, cy - h, 0.0],
        [cx + h, cy - h, 0.0],
        [cx + h, cy + h, 0.0],
        [cx - h, cy + h, 0.0],
    ];
    points(&mut s, &corners);
    cells(&mut s, "Polys", 4, &[0, 1, 2, 3]);
    footer(&mut s);
    s
}

/// Writes `frames` into `dir` as the collection `<stem>.pvd` (see the module doc).
pub fn write(
    frames: &[RawFrame],
    colour: ParticleColour,
    dir: &Path,
    stem: &str,
) -> std::io::Result<Written> {
    std::fs::create_dir_all(dir)?;
    let mut pvd = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"1.0\" byte_order=\"LittleEndian\">\n<Collection>\n",
    );
    let mut files = 0;
    let put = |name: &str, text: &str| crate::io::atomic::write(&dir.join(name), text.as_bytes());
    // The plane under the first frame's agglomerate (as the recordings draw it).
    if let Some(f) = frames.first() {
        let ([cx, cy], h) = crate::record::plane_patch_m(&f.pos_m, &f.radius_m);
        put(&format!("{stem}_plane.vtp"), &plane(cx, cy, h))?;
        files += 1;
    }
    for (k, f) in frames.iter().enumerate() {
        let parts = [
            ("particles", particles(f, colour)),
            (
                "bridges",
                lines(f, &f.bridges, "tension_n", |p| p.tension_n),
            ),
            (
                "contacts",
                lines(f, &f.compressive_contacts, "force_n", |p| -p.tension_n),
            ),
        ];
        for (part, (what, text)) in parts.iter().enumerate() {
            let name = format!("{stem}_{what}_{k:04}.vtp");
            put(&name, text)?;
            files += 1;
            let _ = writeln!(
                pvd,
                "<DataSet timestep=\"{:e}\" part=\"{part}\" name=\"{what}\" file=\"{name}\"/>",
                f.t_s
            );
        }
        let _ = writeln!(
            pvd,
            "<DataSet timestep=\"{:e}\" part=\"3\" name=\"plane\" file=\"{stem}_plane.vtp\"/>",
            f.t_s
        );
    }
    pvd.push_str("</Collection>\n</VTKFile>\n");
    let collection = dir.join(format!("{stem}.pvd"));
    crate::io::atomic::write(&collection, pvd.as_bytes())?;
    Ok(Written {
        collection,
        files: files + 1,
    })
}
