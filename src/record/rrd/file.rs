//! The .rrd file of a recording, written so that it is the same bytes for the same frames: Rerun's
//! chunks fed to its encoder directly, one row each, with row and chunk ids counted from the
//! recording's id (not Rerun's clock), no wall-clock timeline (`log_time`), no start time in the
//! recording's properties, and the footer's manifests in a fixed order ([`canonical_footer`]).
//! (Rerun 0.36's `RecordingStream` adds the first three, and its `FileSink` logs a write error, ends
//! its writer thread and leaves `flush_blocking` waiting for ever; here a failed write, a full disk,
//! is an I/O error of ours.)

use std::io;
use std::path::{Path, PathBuf};

use rerun::log::LogMsg;
use rerun::{StoreId, TimePoint};

use super::{APPLICATION_ID, BLUEPRINT, RecordingIdentity};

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

/// A recording's .rrd file: its encoder, its store and the count of its ids.
pub(super) struct RrdFile {
    encoder: Encoder,
    store_id: StoreId,
    path: PathBuf,
    /// The row and chunk ids: `(recording's tag, messages so far)`.
    ids: (u64, u64),
}

impl RrdFile {
    /// Creates `path` for the recording `identity`: its store, the default blueprint and the
    /// recording's name.
    pub(super) fn create(path: &Path, identity: &RecordingIdentity) -> io::Result<RrdFile> {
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
        let mut file = RrdFile {
            encoder,
            store_id: store_id.clone(),
            path: path.to_path_buf(),
            ids: (tag, 0),
        };
        let source = rerun::external::re_log_types::StoreSource::Other(format!(
            "agglo {}",
            env!("CARGO_PKG_VERSION")
        ));
        let info = LogMsg::SetStoreInfo(rerun::external::re_log_types::SetStoreInfo {
            row_id: file.next_tuid(),
            info: rerun::external::re_log_types::StoreInfo::new(store_id, source),
        });
        file.append(&info)?;
        for m in blueprint_messages()? {
            file.append(&m)?;
        }
        // The recording's name, without the start time Rerun would add.
        let properties = rerun::RecordingInfo::new().with_name(identity.name.as_str());
        file.send(
            rerun::EntityPath::properties(),
            TimePoint::default(),
            &properties,
        )?;
        Ok(file)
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
    pub(super) fn send(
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

    /// Ends the stream, puts its footer in order and syncs the file; returns its size \[bytes\].
    pub(super) fn finish(mut self) -> io::Result<u64> {
        let failed = |e| write_error(&self.path, e);
        self.encoder.finish().map_err(failed)?;
        let out = self.encoder.into_inner().map_err(failed)?;
        let mut file = out.into_inner().map_err(|e| e.into_error())?;
        canonical_footer(&mut file)
            .map_err(|e| io::Error::new(e.kind(), format!("{}: {e}", self.path.display())))?;
        file.sync_all()?;
        file.metadata().map(|m| m.len())
    }
}

fn io_err(e: impl std::error::Error + Send + Sync + 'static) -> io::Error {
    io::Error::other(e)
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
