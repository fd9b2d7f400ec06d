//! Impact frames as a Rerun recording (.rrd, feature `rerun`; rerun 0.36.3's chunks and encoder,
//! written offline to a file, beside the MCAP recording of the same frames).
//!
//! Entities: `world/particles` (Points3D, radii, coloured by `impact.colour_particles_by`: by default
//! the speed on the frame's own range), `world/bridges/tensile` (LineStrips3D, one strip per pulling
//! bridge, radius ∝ force with the frame's strongest at 0.3 r̄ as in each panel of the paper's Fig.
//! 2c,d, colour yellow → red by force, and each bridge's force in newtons as the extra component
//! `tension_n`, shown on selection), `world/contacts/compressive` (LineStrips3D, grey, toggled
//! apart), `world/plane` (static Boxes3D), and the time series under `stress/` (σ_xx, σ_yy, σ_t),
//! `energy/kinetic_j` and `bridges/count`, `bridges/tensile`; with `impact.budget`, the energy budget
//! under `budget/`: each stored energy (`budget/stored/<name>_j`), each mechanism's work
//! (`budget/dissipated/<name>_j`) and their sum `budget/total_j`, flat when the budget closes.
//! Particles coloured by fragment take the frame's fragment labels (the heaviest grey). Timelines: `t`
//! (seconds since first contact), `D_p×1e4` (the travelled distance `D_p = v0 t/<d>` times 10⁴, a
//! sequence because Rerun timelines are integers; 1e-4 resolves every frame) and `frame`; no
//! wall-clock one.
//!
//! Each recording is named by its case's label and identified by its impact's key
//! ([`RecordingIdentity`]), so that `rerun data/runs/<name>/*.rrd` opens the sweep as a gallery of
//! recordings told apart by name; and each embeds the network blueprint `viz/agglo_network.rbl` (made
//! by viz/blueprint.py) as the default blueprint of the application `agglo`: the viewer lays the
//! recording out with it, unless a blueprint is given on its command line.
//!
//! The file is the same bytes for the same frames and identity ([`RrdRecorder`]).

use std::collections::BTreeMap;
use std::io;
use std::path::{Path, PathBuf};

use rerun::log::LogMsg;
use rerun::{StoreId, TimeCell, TimePoint};

use super::{Frame, RecordingSummary};
use crate::scene::impact::ParticleColour;

/// The recording's application id; the blueprints in `viz/` are blueprints for it.
pub const APPLICATION_ID: &str = "agglo";
/// Name of the D_p timeline; its integer value is `D_p × D_P_SCALE`.
pub const D_P_TIMELINE: &str = "D_p×1e4";
/// Scale of the D_p timeline.
pub const D_P_SCALE: f64 = 1e4;

/// The blueprint every recording embeds: `viz/agglo_network.rbl`, as committed (viz/blueprint.py
/// makes it).
pub const BLUEPRINT: &[u8] = include_bytes!("../../viz/agglo_network.rbl");

/// What names a recording in the viewer: its name (the case's label) and its id (the impact's key,
/// the same for every run of that impact).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RecordingIdentity {
    /// The recording's name.
    pub name: String,
    /// The recording's id.
    pub id: String,
}

/// The messages of [`BLUEPRINT`] and the command that makes it the default blueprint of `agglo`: the
/// viewer lays a recording out with it when no other blueprint is active, and a blueprint given on
/// its command line (`rerun case.rrd viz/agglo_spheres.rbl`) wins.
fn blueprint_messages() -> io::Result<Vec<LogMsg>> {
    let decoder = rerun::external::re_log_encoding::DecoderApp::decode_eager(
        std::io::BufReader::new(BLUEPRINT),
    )
    .map_err(io_err)?;
    let mut messages = Vec::new();
    for m in decoder {
        match m.map_err(io_err)? {
            // Our own command follows.
            LogMsg::BlueprintActivationCommand(_) => {}
            m => messages.push(m),
        }
    }
    let id = messages
        .first()
        .map(|m| m.store_id().clone())
        .ok_or_else(|| io::Error::other("viz/agglo_network.rbl holds no blueprint"))?;
    if id.application_id().as_str() != APPLICATION_ID {
        return Err(io::Error::other(format!(
            "viz/agglo_network.rbl is a blueprint for {:?}, not {APPLICATION_ID:?}",
            id.application_id().as_str()
        )));
    }
    messages.push(LogMsg::BlueprintActivationCommand(
        rerun::external::re_log_types::BlueprintActivationCommand {
            blueprint_id: id,
            make_active: false,
            make_default: true,
        },
    ));
    Ok(messages)
}

type EncodeError = rerun::external::re_log_encoding::EncodeError;

/// An encoder's error as an I/O error of the same kind (a full disk stays a full disk).
fn write_error(path: &Path, e: EncodeError) -> io::Error {
    let kind = match &e {
        EncodeError::Write(io) => io.kind(),
        _ => io::ErrorKind::Other,
    };
    io::Error::new(kind, format!("writing {}: {e}", path.display()))
}

type Encoder = rerun::external::re_log_encoding::Encoder<io::BufWriter<std::fs::File>>;

/// Writes frames to a .rrd file.
///
/// The file is a function of the frames and the recording's identity: the messages are encoded here,
/// in the order they are logged, one chunk per entity and frame, with row and chunk ids counted from
/// the recording's id (not Rerun's time-based ones), no wall-clock timeline (`log_time`) and no start
/// time in the recording's properties, and the footer's manifests in a fixed order
/// ([`canonical_footer`]). So two runs of an impact, or a run killed and resumed, write the same bytes.
pub struct RrdRecorder {
    encoder: Encoder,
    store_id: StoreId,
    colour_by: ParticleColour,
    /// The scale of the vertical velocity's colour: v0 [m/s].
    v0_m_s: f32,
    path: PathBuf,
    rows: BTreeMap<String, u64>,
    frames: u64,
    /// The row and chunk ids: `(recording's tag, messages so far)`.
    ids: (u64, u64),
}

fn io_err(e: impl std::error::Error + Send + Sync + 'static) -> io::Error {
    io::Error::other(e)
}

fn rgb(c: colorous::Color) -> rerun::Color {
    rerun::Color::from_rgb(c.r, c.g, c.b)
}

/// A sequential scale for the particles, `x` in [0, 1]: violet through blue to green (d3's "cool",
/// to three quarters), apart from the bridges' yellow → red.
fn cool(x: f32) -> rerun::Color {
    rgb(colorous::COOL.eval_continuous(f64::from(0.75 * x.clamp(0.0, 1.0))))
}

/// The look of each time series: its name and colour (the panels' titles name the colours, and the
/// plots have no legend to cover them).
const SERIES: [(&str, &str, [u8; 3]); 6] = [
    ("stress/sigma_t_pa", "σ_t", [230, 85, 13]),
    ("stress/sigma_xx_pa", "σ_xx", [66, 146, 198]),
    ("stress/sigma_yy_pa", "σ_yy", [116, 196, 118]),
    ("energy/kinetic_j", "kinetic energy", [240, 240, 240]),
    ("bridges/count", "all bridges", [170, 170, 170]),
    ("bridges/tensile", "bridges that pull", [253, 141, 60]),
];

/// The look of the energy budget's `k`-th of `n` stored energies (blues) or works (oranges), and of
/// their sum (white).
fn budget_colour(kind: &str, k: usize, n: usize) -> rerun::Color {
    let x = 0.35 + 0.55 * k as f64 / n.max(2).saturating_sub(1) as f64;
    match kind {
        "stored" => rgb(colorous::BLUES.eval_continuous(x)),
        "dissipated" => rgb(colorous::ORANGES.eval_continuous(x)),
        _ => rerun::Color::from_rgb(240, 240, 240),
    }
}

/// Fragment `k` (0 the heaviest) → colour: the heaviest light grey, so that what breaks off stands out
/// in Tableau's ten colours, in order of mass (then again from the first).
fn fragment_colour(k: u32) -> rerun::Color {
    if k == 0 {
        return rerun::Color::from_rgb(200, 200, 200);
    }
    let c = colorous::TABLEAU10[(k as usize - 1) % colorous::TABLEAU10.len()];
    rerun::Color::from_rgb(c.r, c.g, c.b)
}

/// Force → colour, `x` the force over the frame's strongest: pale yellow (weak) to dark red.
fn force_colour(x: f32) -> rerun::Color {
    rgb(colorous::YELLOW_ORANGE_RED.eval_continuous(f64::from(0.15 + 0.85 * x.clamp(0.0, 1.0))))
}

/// `values` mapped onto [0, 1] by the range of their own: the smallest 0, the largest 1 (all 0 when
/// they are equal).
fn on_own_range(values: &[f32]) -> impl Iterator<Item = f32> + '_ {
    let (lo, hi) = values
        .iter()
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(v), hi.max(v))
        });
    let span = hi - lo;
    values
        .iter()
        .map(move |&v| if span > 0.0 { (v - lo) / span } else { 0.0 })
}

impl RrdRecorder {
    /// Creates `path` for the recording `identity`, with the default blueprint; particles coloured by
    /// `colour_by`, vertical velocities on the scale `v0_m_s`.
    pub fn create(
        path: &Path,
        identity: &RecordingIdentity,
        colour_by: ParticleColour,
        v0_m_s: f64,
    ) -> io::Result<RrdRecorder> {
        let failed = |e| write_error(path, e);
        let encoder = Encoder::new_eager(
            re_build_info::CrateVersion::LOCAL,
            rerun::external::re_log_encoding::rrd::EncodingOptions::PROTOBUF_COMPRESSED,
            // Read too: the footer is read back and reordered in place ([`canonical_footer`]).
            io::BufWriter::new(
                std::fs::OpenOptions::new()
                    .read(true)
                    .write(true)
                    .create(true)
                    .truncate(true)
                    .open(path)?,
            ),
        )
        .map_err(failed)?;
        let store_id = StoreId::recording(APPLICATION_ID, identity.id.as_str());
        // The ids' upper half: the first eight bytes of the recording id's hash, so that two
        // recordings opened together have distinct ids.
        let tag = blake3::hash(identity.id.as_bytes()).as_bytes()[..8]
            .try_into()
            .map(u64::from_be_bytes)
            .expect("eight bytes");
        let mut r = RrdRecorder {
            encoder,
            store_id: store_id.clone(),
            colour_by,
            v0_m_s: v0_m_s as f32,
            path: path.to_path_buf(),
            rows: BTreeMap::new(),
            frames: 0,
            ids: (tag, 0),
        };
        let source = rerun::external::re_log_types::StoreSource::Other(format!(
            "agglo {}",
            env!("CARGO_PKG_VERSION")
        ));
        let info = LogMsg::SetStoreInfo(rerun::external::re_log_types::SetStoreInfo {
            row_id: r.next_tuid(),
            info: rerun::external::re_log_types::StoreInfo::new(store_id, source),
        });
        r.append(&info)?;
        for m in blueprint_messages()? {
            r.append(&m)?;
        }
        // The recording's name, without the start time Rerun would add.
        let properties = rerun::RecordingInfo::new().with_name(identity.name.as_str());
        r.send(
            rerun::EntityPath::properties(),
            TimePoint::default(),
            &properties,
        )?;
        r.log_static("world", &rerun::ViewCoordinates::RIGHT_HAND_Z_UP())?;
        Ok(r)
    }

    /// The next id of the recording's rows and chunks: the recording's tag, then a count.
    fn next_tuid(&mut self) -> rerun::external::re_tuid::Tuid {
        self.ids.1 += 1;
        rerun::external::re_tuid::Tuid::from_nanos_and_inc(self.ids.0, self.ids.1)
    }

    fn append(&mut self, m: &LogMsg) -> io::Result<()> {
        let path = &self.path;
        self.encoder
            .append(m)
            .map(|_| ())
            .map_err(|e| write_error(path, e))
    }

    /// One chunk of one row: `what` at `entity`, at `time` (empty: static).
    fn send(
        &mut self,
        entity: rerun::EntityPath,
        time: TimePoint,
        what: &dyn rerun::AsComponents,
    ) -> io::Result<()> {
        let chunk_id = rerun::log::ChunkId::from_tuid(self.next_tuid());
        let row_id = rerun::log::RowId::from_tuid(self.next_tuid());
        let chunk = rerun::log::Chunk::builder_with_id(chunk_id, entity)
            .with_archetype(row_id, time, what)
            .build()
            .map_err(io_err)?;
        let msg = chunk.to_arrow_msg().map_err(io_err)?;
        self.append(&LogMsg::ArrowMsg(self.store_id.clone(), msg))
    }

    fn log(
        &mut self,
        time: &TimePoint,
        entity: &str,
        what: &dyn rerun::AsComponents,
    ) -> io::Result<()> {
        self.send(entity.into(), time.clone(), what)?;
        *self.rows.entry(entity.to_owned()).or_default() += 1;
        Ok(())
    }

    fn log_static(&mut self, entity: &str, what: &dyn rerun::AsComponents) -> io::Result<()> {
        self.log(&TimePoint::default(), entity, what)
    }

    /// Logs one frame.
    pub fn frame(&mut self, f: &Frame) -> io::Result<()> {
        let time = TimePoint::from([
            (
                "t",
                TimeCell::from_duration_nanos(i64::try_from(f.t_ns()).unwrap_or(i64::MAX)),
            ),
            ("frame", TimeCell::from_sequence(self.frames as i64)),
            (
                D_P_TIMELINE,
                TimeCell::from_sequence((f.raw.d_p * D_P_SCALE).round() as i64),
            ),
        ]);
        let time = &time;
        let mean_r = f.mean_radius_m();
        if self.frames == 0 {
            let ([cx, cy], half) = f.plane_patch_m();
            self.log_static(
                "world/plane",
                &rerun::Boxes3D::from_centers_and_half_sizes(
                    [[cx, cy, -0.05 * mean_r]],
                    [[half, half, 0.05 * mean_r]],
                )
                .with_colors([rerun::Color::from_unmultiplied_rgba(128, 128, 128, 128)]),
            )?;
        }
        let colours = self.particle_colours(f);
        self.log(
            time,
            "world/particles",
            &rerun::Points3D::new(f.raw.pos_m.iter().copied())
                .with_radii(f.raw.radius_m.iter().copied())
                .with_colors(colours),
        )?;
        let tensile: Vec<_> = f.raw.bridges.iter().filter(|b| b.tension_n > 0.0).collect();
        let f_max = tensile
            .iter()
            .map(|b| b.tension_n)
            .fold(f32::MIN_POSITIVE, f32::max);
        let strip = |i: u32, j: u32| vec![f.raw.pos_m[i as usize], f.raw.pos_m[j as usize]];
        let strips = rerun::LineStrips3D::new(tensile.iter().map(|b| strip(b.i, b.j)))
            .with_radii(tensile.iter().map(|b| 0.3 * mean_r * b.tension_n / f_max))
            .with_colors(tensile.iter().map(|b| force_colour(b.tension_n / f_max)));
        let forces = rerun::AnyValues::default().with_component::<rerun::components::Scalar>(
            "tension_n",
            tensile.iter().map(|b| f64::from(b.tension_n)),
        );
        self.log(
            time,
            "world/bridges/tensile",
            &[&strips as &dyn rerun::AsComponents, &forces],
        )?;
        self.log(
            time,
            "world/contacts/compressive",
            &rerun::LineStrips3D::new(f.raw.compressive_contacts.iter().map(|c| strip(c.i, c.j)))
                .with_radii([0.05 * mean_r])
                .with_colors([rerun::Color::from_rgb(150, 150, 170)]),
        )?;
        if self.frames == 0 {
            for (path, name, [r, g, b]) in SERIES {
                self.log_static(
                    path,
                    &rerun::SeriesLines::new()
                        .with_names([name])
                        .with_colors([rerun::Color::from_rgb(r, g, b)]),
                )?;
            }
            if let Some(b) = &f.budget {
                let stored: Vec<_> = b.stored.named_j().into_iter().collect();
                let works: Vec<_> = b.dissipation.named_j().into_iter().collect();
                for (kind, names) in [("stored", &stored), ("dissipated", &works)] {
                    for (k, (name, _)) in names.iter().enumerate() {
                        self.log_static(
                            &format!("budget/{kind}/{name}"),
                            &rerun::SeriesLines::new()
                                .with_names([format!("{kind}: {}", name.trim_end_matches("_j"))])
                                .with_colors([budget_colour(kind, k, names.len())]),
                        )?;
                    }
                }
                self.log_static(
                    "budget/total_j",
                    &rerun::SeriesLines::new()
                        .with_names(["stored + dissipated"])
                        .with_colors([budget_colour("total", 0, 1)]),
                )?;
            }
        }
        let s = &f.sample;
        for (path, value) in [
            ("stress/sigma_xx_pa", s.sigma_xx_pa),
            ("stress/sigma_yy_pa", s.sigma_yy_pa),
            ("stress/sigma_t_pa", s.sigma_t_pa),
            ("energy/kinetic_j", s.kinetic_energy_j),
            ("bridges/count", s.n_bridges as f64),
            ("bridges/tensile", s.n_tensile_bridges as f64),
        ] {
            self.log(time, path, &rerun::Scalars::new([value]))?;
        }
        if let Some(b) = &f.budget {
            // The energy budget: what is stored, what each mechanism took, and their sum (flat when
            // the budget closes).
            for (name, value) in b.stored.named_j() {
                self.log(
                    time,
                    &format!("budget/stored/{name}"),
                    &rerun::Scalars::new([value]),
                )?;
            }
            for (name, value) in b.dissipation.named_j() {
                self.log(
                    time,
                    &format!("budget/dissipated/{name}"),
                    &rerun::Scalars::new([value]),
                )?;
            }
            let total = b.stored.total_j() + b.dissipation.total_j();
            self.log(time, "budget/total_j", &rerun::Scalars::new([total]))?;
        }
        self.frames += 1;
        Ok(())
    }

    /// One colour per particle, by `self.colour_by`.
    fn particle_colours(&self, f: &Frame) -> Vec<rerun::Color> {
        let v0 = self.v0_m_s.max(f32::MIN_POSITIVE);
        match self.colour_by {
            ParticleColour::Speed => {
                let speeds: Vec<f32> = (f.raw.vel_m_s.iter())
                    .map(|v| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt())
                    .collect();
                on_own_range(&speeds).map(|x| cool(1.0 - x)).collect()
            }
            ParticleColour::VerticalVelocity => f
                .raw
                .vel_m_s
                .iter()
                .map(|v| {
                    // RED_BLUE runs red (0) to blue (1): falling particles blue, rebounding red.
                    let x = 0.5 - 0.5 * (v[2] / v0).clamp(-1.0, 1.0);
                    rgb(colorous::RED_BLUE.eval_continuous(f64::from(x)))
                })
                .collect(),
            ParticleColour::Bridges => {
                let mut n = vec![0u32; f.raw.pos_m.len()];
                for b in &f.raw.bridges {
                    n[b.i as usize] += 1;
                    n[b.j as usize] += 1;
                }
                n.iter().map(|&k| cool(k as f32 / 12.0)).collect()
            }
            ParticleColour::Fragment => match &f.fragment {
                Some(label) => label.iter().map(|&k| fragment_colour(k)).collect(),
                None => vec![fragment_colour(0); f.raw.pos_m.len()],
            },
        }
    }

    /// Flushes and closes the file; returns the frames, the rows logged per entity and the file size.
    pub fn finish(mut self) -> io::Result<RecordingSummary> {
        let failed = |e| write_error(&self.path, e);
        self.encoder.finish().map_err(failed)?;
        let out = self.encoder.into_inner().map_err(failed)?;
        let mut file = out.into_inner().map_err(|e| e.into_error())?;
        canonical_footer(&mut file)
            .map_err(|e| io::Error::new(e.kind(), format!("{}: {e}", self.path.display())))?;
        file.sync_all()?;
        Ok(RecordingSummary {
            frames: self.frames,
            messages: self.rows,
            bytes: std::fs::metadata(&self.path)?.len(),
        })
    }
}

/// Rewrites the footer of a finished .rrd file (Rerun's index of each store's chunks, one manifest
/// per store: the recording and its blueprint) in a fixed order, in place: the manifests in the order
/// of their bytes, and in each the columns of its schema by name. rerun 0.36.3 builds both through
/// hash maps, so their order changes from run to run; what they say does not.
fn canonical_footer(file: &mut std::fs::File) -> io::Result<()> {
    use re_protos::external::prost::Message as _;
    use rerun::external::arrow::datatypes::Schema;
    use rerun::external::re_log_encoding::{
        Decodable, Encodable, MessageHeader, MessageKind, StreamFooter, ToApplication, ToTransport,
    };
    use std::io::{Read, Seek, SeekFrom, Write};
    let codec = |e: rerun::external::re_log_encoding::CodecError| {
        io::Error::new(io::ErrorKind::InvalidData, format!("the footer: {e}"))
    };
    let read_at = |file: &mut std::fs::File, at: u64, len: u64| -> io::Result<Vec<u8>> {
        let mut bytes = vec![0; usize::try_from(len).map_err(io_err)?];
        file.seek(SeekFrom::Start(at))?;
        file.read_exact(&mut bytes)?;
        Ok(bytes)
    };
    let size = file.metadata()?.len();
    let tail_len = (StreamFooter::ENCODED_SIZE_BYTES as u64).min(size);
    let footer =
        StreamFooter::from_rrd_bytes(&read_at(file, size - tail_len, tail_len)?).map_err(codec)?;
    let [entry] = footer.entries[..] else {
        return Err(io::Error::other("a footer of one entry expected"));
    };
    let span = entry.rrd_footer_byte_span_from_start_excluding_header;
    let header_at = span
        .start
        .checked_sub(MessageHeader::ENCODED_SIZE_BYTES as u64)
        .ok_or_else(|| io::Error::other("a footer without its header"))?;
    let payload = read_at(file, span.start, span.len)?;
    let stored =
        re_protos::log_msg::v1alpha1::RrdFooter::from_rrd_bytes(&payload).map_err(codec)?;
    let mut manifests = Vec::new();
    for mut m in stored
        .to_application(())
        .map_err(codec)?
        .manifests
        .into_values()
    {
        let mut fields = m.sorbet_schema.fields().to_vec();
        fields.sort_by(|a, b| a.name().cmp(b.name()));
        m.sorbet_schema = Schema::new_with_metadata(fields, m.sorbet_schema.metadata().clone());
        manifests.push(m.to_transport(()).map_err(codec)?);
    }
    manifests.sort_by_cached_key(|m| m.encode_to_vec());
    let mut payload = Vec::new();
    re_protos::log_msg::v1alpha1::RrdFooter { manifests }
        .to_rrd_bytes(&mut payload)
        .map_err(codec)?;
    let mut out = Vec::new();
    MessageHeader {
        kind: MessageKind::End,
        len: payload.len() as u64,
    }
    .to_rrd_bytes(&mut out)
    .map_err(codec)?;
    out.extend_from_slice(&payload);
    StreamFooter::from_rrd_footer_bytes(span.start, &payload)
        .to_rrd_bytes(&mut out)
        .map_err(codec)?;
    file.seek(SeekFrom::Start(header_at))?;
    file.write_all(&out)?;
    file.set_len(header_at + out.len() as u64)?;
    Ok(())
}

impl super::FrameSink for RrdRecorder {
    fn frame(&mut self, f: &Frame) -> std::io::Result<()> {
        RrdRecorder::frame(self, f)
    }

    fn finish(self: Box<Self>) -> std::io::Result<RecordingSummary> {
        RrdRecorder::finish(*self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::measure::Sample;
    use crate::record::{PairForce, RawFrame};

    /// Three particles: at rest, falling at v0, rebounding at v0/2; a bridge between the first two.
    fn frame() -> Frame {
        Frame {
            raw: RawFrame {
                step: 0,
                t_s: 0.0,
                d_p: 0.0,
                pos_m: vec![[0.0; 3], [1e-3, 0.0, 0.0], [2e-3, 0.0, 0.0]],
                radius_m: vec![4e-4; 3],
                vel_m_s: vec![[0.0; 3], [0.0, 0.0, -2.0], [0.0, 0.0, 1.0]],
                bridges: vec![PairForce {
                    i: 0,
                    j: 1,
                    tension_n: 1e-4,
                }],
                compressive_contacts: Vec::new(),
                plane_contacts: Vec::new(),
            },
            sample: Sample::default(),
            fragment: None,
            budget: None,
        }
    }

    fn colours(by: ParticleColour) -> Vec<rerun::Color> {
        colours_of(by, &frame())
    }

    fn colours_of(by: ParticleColour, f: &Frame) -> Vec<rerun::Color> {
        let dir = tempfile::tempdir().unwrap();
        let identity = RecordingIdentity {
            name: "test".into(),
            id: "0".repeat(64),
        };
        let r = RrdRecorder::create(&dir.path().join("c.rrd"), &identity, by, 2.0).unwrap();
        let c = r.particle_colours(f);
        r.finish().unwrap();
        c
    }

    #[test]
    fn particles_coloured_by_fragment_take_the_frames_labels() {
        // The bridged pair is the heaviest fragment (0); the third particle left alone is fragment 1.
        let mut f = frame();
        f.fragment = Some(vec![0, 0, 1]);
        let c = colours_of(ParticleColour::Fragment, &f);
        let grey = rerun::Color::from_rgb(200, 200, 200);
        let first = colorous::TABLEAU10[0];
        assert_eq!(
            c,
            [
                grey,
                grey,
                rerun::Color::from_rgb(first.r, first.g, first.b)
            ]
        );
        // The eleventh fragment after the heaviest takes the first colour again.
        assert_eq!(fragment_colour(11), fragment_colour(1));
        // A frame without labels is one fragment.
        assert_eq!(colours_of(ParticleColour::Fragment, &frame()), [grey; 3]);
    }

    #[test]
    fn speeds_are_coloured_on_the_frame_s_range_and_vertical_velocities_on_v0() {
        let ends =
            |m: colorous::Gradient| [rgb(m.eval_continuous(0.0)), rgb(m.eval_continuous(1.0))];
        // Speeds 0, v0 and v0/2: the slowest at the scale's bright end, the fastest at its dark one.
        let speed = colours(ParticleColour::Speed);
        assert_eq!(
            speed[0],
            rgb(colorous::COOL.eval_continuous(0.75)),
            "at rest"
        );
        assert_eq!(
            speed[1],
            rgb(colorous::COOL.eval_continuous(0.0)),
            "the fastest"
        );
        assert_eq!(speed[2], cool(0.5), "half way");
        // The same frame ten times slower: the same colours (on a scale fixed by v0, the fastest
        // would be near the start).
        let mut slow = frame();
        for v in &mut slow.raw.vel_m_s {
            *v = v.map(|c| 0.1 * c);
        }
        assert_eq!(colours_of(ParticleColour::Speed, &slow), speed);
        // Every particle at the same speed: one colour.
        let mut same = frame();
        same.raw.vel_m_s = vec![[0.0, 0.0, -2.0]; 3];
        let c = colours_of(ParticleColour::Speed, &same);
        assert_eq!(c, [cool(1.0); 3]);
        let [red, blue] = ends(colorous::RED_BLUE);
        let vz = colours(ParticleColour::VerticalVelocity);
        assert_eq!(vz[1], blue, "falling at v0");
        assert_eq!(vz[2], rgb(colorous::RED_BLUE.eval_continuous(0.25)));
        assert_ne!(vz[2], red, "rebounding at v0/2 is not the end of the scale");
        let bridges = colours(ParticleColour::Bridges);
        assert_eq!(bridges[2], cool(0.0), "no bridge");
        assert_eq!(bridges[0], cool(1.0 / 12.0));
        assert_eq!(bridges[0], bridges[1]);
    }

    #[test]
    fn the_strongest_bridge_of_a_frame_is_the_reddest() {
        assert_eq!(
            force_colour(1.0),
            rgb(colorous::YELLOW_ORANGE_RED.eval_continuous(1.0))
        );
        assert_eq!(force_colour(2.0), force_colour(1.0));
        assert_ne!(force_colour(0.1), force_colour(1.0));
    }
}
