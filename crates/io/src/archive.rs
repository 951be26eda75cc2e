//! Bake archives: one versioned, checksummed container for every bake.
//!
//! # Layout
//!
//! An archive is a plain [safetensors](https://github.com/huggingface/safetensors) file
//! (any safetensors reader opens it): an 8-byte little-endian header length, a JSON header,
//! then the tensor bytes. The JSON's `__metadata__` holds exactly one entry, `"prt"`, whose
//! value is the archive header as `key=value` lines in a fixed order:
//!
//! ```text
//! magic=prt-bake-archive
//! kind=transfer                 (ArchiveKind::name)
//! format_version=1
//! n_bands=4
//! n_items=9426                  items in this file (axis 0 of every tensor)
//! first_item=9426               global index of the first one
//! n_items_total=37706           items of the whole bake
//! seed=0
//! n_samples=64
//! shard=1/4
//! mesh_hash=xxh3:1f0e…          (mesh_hash of the source mesh; 0 when none)
//! tool_version=prt 0.1.0
//! param.transfer_kind=shadowed  (kind-specific parameters, in the writer's order)
//! checksum=crc32:89abcdef
//! ```
//!
//! The checksum is CRC-32 over the header text before the `checksum=` line, then for each
//! tensor in name order its name, dtype, shape and bytes: a bit flip anywhere in the file is
//! caught (by the container's own validation, or by the checksum). One metadata key and
//! sorted tensors make the bytes a pure function of the content, which is what lets
//! [`merge_archives`] reproduce a single-process bake byte for byte.
//!
//! # Guarantees
//!
//! Written through [`crate::write_atomically`]; read by memory-mapping the file. Readers
//! ([`read_archive`]) refuse a file over the size limit before mapping it, a foreign or
//! truncated container, a wrong [`ArchiveKind`], a newer format version, a mesh hash other
//! than the expected one, a checksum mismatch, and tensors whose sizes disagree with the
//! header — each as an [`IoError`] naming the file.
//!
//! Every tensor of an archive is per item: axis 0 has `n_items` rows. That is what shards
//! split and [`merge_archives`] concatenates.

use std::io::Write;
use std::path::{Path, PathBuf};

use prt_scene::TriangleMesh;

use crate::{IoError, Limits};

/// The newest archive format this build reads and the one it writes.
pub const ARCHIVE_FORMAT_VERSION: u32 = 1;

/// First line of every archive header.
const MAGIC: &str = "prt-bake-archive";

/// The one `__metadata__` key.
const METADATA_KEY: &str = "prt";

/// Longest header text accepted (the parameters are a few short lines).
const MAX_HEADER_TEXT: usize = 64 * 1024;

/// What a bake archive holds. New bakes add a variant (with a new `name`); readers of an
/// older build then refuse the file by name instead of misreading it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum ArchiveKind {
    /// Per-vertex SH transfer vectors (`prt bake transfer`): tensor `vectors`, `[n, n_bands²]`.
    TransferVectors,
    /// A bounding sphere set (`prt bake spheres`): tensor `spheres`, `[n, 4]` (x, y, z, r).
    SphereSet,
    /// Per-vertex SH logs of self-visibility (`prt bake selfvis`): tensor `logs`, `[n, n_bands²]`.
    SelfVisibilityLogs,
    /// Bi-scale data (`prt btf synth` / `prt btf fit`): a BTF or an RTT with its ZH lobes,
    /// per texel (`param.content` = `btf` or `rtt`; layouts in `prt_io::btf`).
    Biscale,
    /// All-frequency transfer (`prt allfreq bake`): tensors `frames` `[n, 9]` (f32 tangent
    /// frames) and `visibility` `[n, words]` (u32 bits per 2×2 sub-direction of each cube texel);
    /// `prt allfreq compress` stores its biclusters as one item (`param.content` = `biclustered`).
    AllFreqTransfer,
    /// An intersection field (`prt ifield bake`): items are line-space slices; tensors
    /// `page_runs`, `runs`, `ids` (u32, padded to `[n, w]`, true lengths in `param.len_*`).
    IntersectionField,
}

impl ArchiveKind {
    /// Every kind this build knows.
    pub const ALL: [ArchiveKind; 6] = [
        ArchiveKind::TransferVectors,
        ArchiveKind::SphereSet,
        ArchiveKind::SelfVisibilityLogs,
        ArchiveKind::Biscale,
        ArchiveKind::AllFreqTransfer,
        ArchiveKind::IntersectionField,
    ];

    /// The name stored in the header.
    pub fn name(self) -> &'static str {
        match self {
            ArchiveKind::TransferVectors => "transfer",
            ArchiveKind::SphereSet => "spheres",
            ArchiveKind::SelfVisibilityLogs => "selfvis",
            ArchiveKind::Biscale => "biscale",
            ArchiveKind::AllFreqTransfer => "allfreq",
            ArchiveKind::IntersectionField => "ifield",
        }
    }

    /// A description for messages.
    pub fn describe(self) -> &'static str {
        match self {
            ArchiveKind::TransferVectors => "transfer vectors",
            ArchiveKind::SphereSet => "a sphere set",
            ArchiveKind::SelfVisibilityLogs => "self-visibility logs",
            ArchiveKind::Biscale => "bi-scale data (btf or rtt)",
            ArchiveKind::AllFreqTransfer => "all-frequency transfer",
            ArchiveKind::IntersectionField => "an intersection field",
        }
    }

    /// The kind named `name`.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.name() == name)
    }
}

/// The header of an archive (see the module docs for the stored form).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ArchiveHeader {
    /// What the archive holds.
    pub kind: ArchiveKind,
    /// Format version it was written with.
    pub format_version: u32,
    /// SH band count (0 where not applicable, e.g. sphere sets).
    pub n_bands: u32,
    /// Items (rows of every tensor) in this file.
    pub n_items: u64,
    /// Global index of the first item.
    pub first_item: u64,
    /// Items of the whole bake.
    pub n_items_total: u64,
    /// Seed of the bake.
    pub seed: u64,
    /// Samples per item.
    pub n_samples: u32,
    /// Shard index `i` of `shard_count` (`0/1` for a whole bake).
    pub shard_index: u32,
    /// Number of shards the bake was split into.
    pub shard_count: u32,
    /// [`mesh_hash`] of the source mesh (0 when there is none).
    pub mesh_hash: u64,
    /// Producer, e.g. `prt 0.1.0`.
    pub tool_version: String,
    /// Kind-specific parameters, `(key, value)` in the writer's order; keys are
    /// `[a-z0-9_.]+`, values one line.
    pub params: Vec<(String, String)>,
}

impl ArchiveHeader {
    /// A header of `kind` at the current format version with zero counts and no parameters.
    pub fn new(kind: ArchiveKind) -> Self {
        ArchiveHeader {
            kind,
            format_version: ARCHIVE_FORMAT_VERSION,
            n_bands: 0,
            n_items: 0,
            first_item: 0,
            n_items_total: 0,
            seed: 0,
            n_samples: 0,
            shard_index: 0,
            shard_count: 1,
            mesh_hash: 0,
            tool_version: String::new(),
            params: Vec::new(),
        }
    }

    /// The value of parameter `key`.
    pub fn param(&self, key: &str) -> Option<&str> {
        self.params
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }

    /// The header text without the checksum line.
    fn text(&self) -> String {
        let mut t = String::new();
        let mut line = |k: &str, v: &dyn std::fmt::Display| t.push_str(&format!("{k}={v}\n"));
        line("magic", &MAGIC);
        line("kind", &self.kind.name());
        line("format_version", &self.format_version);
        line("n_bands", &self.n_bands);
        line("n_items", &self.n_items);
        line("first_item", &self.first_item);
        line("n_items_total", &self.n_items_total);
        line("seed", &self.seed);
        line("n_samples", &self.n_samples);
        line(
            "shard",
            &format!("{}/{}", self.shard_index, self.shard_count),
        );
        line("mesh_hash", &format!("xxh3:{:016x}", self.mesh_hash));
        line("tool_version", &self.tool_version);
        for (k, v) in &self.params {
            line(&format!("param.{k}"), v);
        }
        t
    }
}

/// The element type of a tensor.
#[derive(Clone, Debug, PartialEq)]
pub enum TensorData {
    /// 32-bit floats.
    F32(Vec<f32>),
    /// 32-bit unsigned integers (indices, counts).
    U32(Vec<u32>),
}

impl TensorData {
    fn len(&self) -> usize {
        match self {
            TensorData::F32(v) => v.len(),
            TensorData::U32(v) => v.len(),
        }
    }

    fn dtype_name(&self) -> &'static str {
        match self {
            TensorData::F32(_) => "F32",
            TensorData::U32(_) => "U32",
        }
    }

    fn bytes(&self) -> Vec<u8> {
        match self {
            TensorData::F32(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            TensorData::U32(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
        }
    }
}

/// One named tensor: row-major `shape`, axis 0 is the item axis.
#[derive(Clone, Debug, PartialEq)]
pub struct Tensor {
    /// Name (`[a-z0-9_]+`).
    pub name: String,
    /// Shape; its product is the element count.
    pub shape: Vec<usize>,
    /// Elements.
    pub data: TensorData,
}

impl Tensor {
    /// An f32 tensor of `n_items` rows of `row` values.
    pub fn f32_rows(name: &str, row: usize, data: Vec<f32>) -> Self {
        let n = data.len().checked_div(row).unwrap_or(0);
        Tensor {
            name: name.to_owned(),
            shape: vec![n, row],
            data: TensorData::F32(data),
        }
    }
}

/// A header and its tensors: what [`write_archive`] stores and [`read_archive`] returns.
#[derive(Clone, Debug, PartialEq)]
pub struct Archive {
    /// The header.
    pub header: ArchiveHeader,
    /// The tensors, any order (stored by name).
    pub tensors: Vec<Tensor>,
}

impl Archive {
    /// The f32 tensor `name` and its shape, or an error naming `path`.
    pub fn f32_tensor(&self, path: &Path, name: &str) -> Result<(&[f32], &[usize]), IoError> {
        match self.tensors.iter().find(|t| t.name == name) {
            Some(Tensor {
                shape,
                data: TensorData::F32(v),
                ..
            }) => Ok((v, shape)),
            Some(_) => Err(IoError::invalid(
                path,
                format!("tensor {name:?} is not f32"),
            )),
            None => Err(IoError::invalid(
                path,
                format!("{} archive has no tensor {name:?}", self.header.kind.name()),
            )),
        }
    }

    /// The f32 tensor `name` as `n_items` rows of exactly `row` values.
    pub fn f32_rows(&self, path: &Path, name: &str, row: usize) -> Result<&[f32], IoError> {
        let (v, shape) = self.f32_tensor(path, name)?;
        if shape.len() != 2 || shape[1] != row {
            return Err(IoError::invalid(
                path,
                format!("tensor {name:?} has shape {shape:?}, expected [n, {row}]"),
            ));
        }
        Ok(v)
    }
}

/// What a reader expects of an archive; `None` accepts anything.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ArchiveExpect {
    /// The kind.
    pub kind: Option<ArchiveKind>,
    /// The [`mesh_hash`] of the mesh the caller will apply the bake to.
    pub mesh_hash: Option<u64>,
}

/// The identity of a mesh for archives: xxh3-64 of the vertex and triangle counts, the
/// positions' f32 bytes and the triangles' u32 bytes (little endian). Normals, UVs and
/// tangents are not part of it.
pub fn mesh_hash(mesh: &TriangleMesh) -> u64 {
    let mut h = xxhash_rust::xxh3::Xxh3::new();
    h.update(&(mesh.positions.len() as u64).to_le_bytes());
    h.update(&(mesh.triangles.len() as u64).to_le_bytes());
    for p in &mesh.positions {
        for c in p.to_array() {
            h.update(&c.to_le_bytes());
        }
    }
    for t in &mesh.triangles {
        for i in t {
            h.update(&i.to_le_bytes());
        }
    }
    h.digest()
}

fn valid_key(k: &str) -> bool {
    !k.is_empty()
        && k.bytes()
            .all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'_' || b == b'.')
}

fn checksum(text: &str, tensors: &[(&str, &str, &[usize], &[u8])]) -> String {
    let mut h = crc32fast::Hasher::new();
    h.update(text.as_bytes());
    for (name, dtype, shape, data) in tensors {
        h.update(name.as_bytes());
        h.update(&[0]);
        h.update(dtype.as_bytes());
        for s in *shape {
            h.update(&(*s as u64).to_le_bytes());
        }
        h.update(data);
    }
    format!("crc32:{:08x}", h.finalize())
}

/// The archive's bytes (what [`write_archive`] writes). Refuses headers that cannot be
/// stored (bad parameter keys or values with line breaks), tensors whose element count is
/// not the product of their shape or whose axis 0 is not `n_items`, and non-finite floats.
pub fn archive_bytes(path: &Path, archive: &Archive) -> Result<Vec<u8>, IoError> {
    let h = &archive.header;
    for (k, v) in &h.params {
        if !valid_key(k) || v.contains('\n') || v.contains('\r') {
            return Err(IoError::invalid(
                path,
                format!("archive parameter {k:?} = {v:?} cannot be stored"),
            ));
        }
    }
    if h.tool_version.contains('\n') {
        return Err(IoError::invalid(path, "tool version contains a line break"));
    }
    let mut tensors: Vec<&Tensor> = archive.tensors.iter().collect();
    tensors.sort_by(|a, b| a.name.cmp(&b.name));
    let bytes: Vec<Vec<u8>> = tensors.iter().map(|t| t.data.bytes()).collect();
    for (i, t) in tensors.iter().enumerate() {
        if !valid_key(&t.name) || (i > 0 && tensors[i - 1].name == t.name) {
            return Err(IoError::invalid(
                path,
                format!("tensor name {:?} is invalid or repeated", t.name),
            ));
        }
        let count = t.shape.iter().try_fold(1usize, |a, &s| a.checked_mul(s));
        if count != Some(t.data.len()) || t.shape.first().map(|&n| n as u64) != Some(h.n_items) {
            return Err(IoError::invalid(
                path,
                format!(
                    "tensor {:?} has shape {:?} and {} values for {} items",
                    t.name,
                    t.shape,
                    t.data.len(),
                    h.n_items
                ),
            ));
        }
        if let TensorData::F32(v) = &t.data
            && let Some(k) = v.iter().position(|x| !x.is_finite())
        {
            return Err(IoError::invalid(
                path,
                format!(
                    "tensor {:?} value {k} is {}: archives hold finite values only",
                    t.name, v[k]
                ),
            ));
        }
    }
    let text = h.text();
    let parts: Vec<(&str, &str, &[usize], &[u8])> = tensors
        .iter()
        .zip(&bytes)
        .map(|(t, b)| {
            (
                t.name.as_str(),
                t.data.dtype_name(),
                t.shape.as_slice(),
                b.as_slice(),
            )
        })
        .collect();
    let full = format!("{text}checksum={}\n", checksum(&text, &parts));
    let views = tensors
        .iter()
        .zip(&bytes)
        .map(|(t, b)| {
            let dtype = match t.data {
                TensorData::F32(_) => safetensors::Dtype::F32,
                TensorData::U32(_) => safetensors::Dtype::U32,
            };
            safetensors::tensor::TensorView::new(dtype, t.shape.clone(), b)
                .map(|v| (t.name.clone(), v))
                .map_err(|e| IoError::invalid(path, format!("tensor {:?}: {e}", t.name)))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let metadata = std::collections::HashMap::from([(METADATA_KEY.to_owned(), full)]);
    safetensors::tensor::serialize(views, Some(metadata))
        .map_err(|e| IoError::invalid(path, format!("safetensors: {e}")))
}

/// Writes `archive` to `path` atomically (temporary file, then rename).
pub fn write_archive(path: &Path, archive: &Archive) -> Result<(), IoError> {
    let bytes = archive_bytes(path, archive)?;
    crate::write_atomically(path, |w| {
        w.write_all(&bytes).map_err(|e| IoError::io(path, e))
    })
}

/// Reads the archive at `path` (memory-mapped), checking it against `expect` and against
/// the default [`Limits`] (`max_file_bytes`).
pub fn read_archive(path: &Path, expect: &ArchiveExpect) -> Result<Archive, IoError> {
    read_archive_with(path, expect, &Limits::default())
}

/// [`read_archive`] with explicit limits.
pub fn read_archive_with(
    path: &Path,
    expect: &ArchiveExpect,
    limits: &Limits,
) -> Result<Archive, IoError> {
    let file = std::fs::File::open(path).map_err(|e| IoError::io(path, e))?;
    let meta = file.metadata().map_err(|e| IoError::io(path, e))?;
    if !meta.is_file() {
        return Err(IoError::invalid(path, "not a regular file"));
    }
    let len = meta.len();
    if len > limits.max_file_bytes {
        return Err(IoError::limit(
            path,
            format!("file has {len} bytes, limit {}", limits.max_file_bytes),
        ));
    }
    if len == 0 {
        return Err(IoError::invalid(path, "empty file: not a bake archive"));
    }
    let map = map_file(&file).map_err(|e| IoError::io(path, e))?;
    archive_from_bytes(path, &map, expect)
}

/// Maps `file` read-only.
#[allow(unsafe_code)]
fn map_file(file: &std::fs::File) -> std::io::Result<memmap2::Mmap> {
    // SAFETY: the map is read-only and lives only while the archive is parsed and copied
    // out; another process truncating the file meanwhile could fault the reader (SIGBUS),
    // which is the documented caveat of memory-mapped reads. Archives are written by
    // rename, so an archive being replaced keeps the old inode mapped intact.
    unsafe { memmap2::Mmap::map(file) }
}

/// Parses an archive from its bytes (`path` names it in errors).
pub fn archive_from_bytes(
    path: &Path,
    bytes: &[u8],
    expect: &ArchiveExpect,
) -> Result<Archive, IoError> {
    let corrupt = |what: String| {
        IoError::invalid(
            path,
            format!("not a valid bake archive (truncated or corrupt): {what}"),
        )
    };
    let st = safetensors::SafeTensors::deserialize(bytes)
        .map_err(|e| corrupt(format!("safetensors: {e}")))?;
    let (_, metadata) = safetensors::SafeTensors::read_metadata(bytes)
        .map_err(|e| corrupt(format!("safetensors: {e}")))?;
    let full = metadata
        .metadata()
        .as_ref()
        .and_then(|m| m.get(METADATA_KEY))
        .ok_or_else(|| corrupt("no prt header in the safetensors metadata".into()))?;
    if full.len() > MAX_HEADER_TEXT {
        return Err(corrupt(format!("header of {} bytes", full.len())));
    }
    let (text, stored_sum) = match full.rfind("checksum=") {
        Some(at) => (&full[..at], full[at..].trim_end_matches('\n')),
        None => return Err(corrupt("header has no checksum".into())),
    };
    let header = parse_header(path, text)?;
    // Refuse a newer version before anything else: its checksum may be computed otherwise.
    if header.format_version > ARCHIVE_FORMAT_VERSION {
        return Err(IoError::unsupported(
            path,
            format!(
                "archive format version {} was written by a newer prt; this build reads up to {ARCHIVE_FORMAT_VERSION}",
                header.format_version
            ),
        ));
    }
    let mut names: Vec<String> = st.names().into_iter().map(str::to_owned).collect();
    names.sort();
    let mut views = Vec::with_capacity(names.len());
    for name in &names {
        let view = st
            .tensor(name)
            .map_err(|e| corrupt(format!("tensor {name:?}: {e}")))?;
        let dtype = match view.dtype() {
            safetensors::Dtype::F32 => "F32",
            safetensors::Dtype::U32 => "U32",
            other => {
                return Err(IoError::unsupported(
                    path,
                    format!("tensor {name:?} has dtype {other:?}"),
                ));
            }
        };
        views.push((name.as_str(), dtype, view));
    }
    let parts: Vec<(&str, &str, &[usize], &[u8])> = views
        .iter()
        .map(|(n, d, v)| (*n, *d, v.shape(), v.data()))
        .collect();
    let computed = checksum(text, &parts);
    if stored_sum != format!("checksum={computed}") {
        return Err(IoError::invalid(
            path,
            format!(
                "checksum mismatch (stored {:?}, computed {computed:?}): the file is corrupt",
                stored_sum.trim_start_matches("checksum=")
            ),
        ));
    }
    if let Some(kind) = expect.kind
        && kind != header.kind
    {
        return Err(IoError::invalid(
            path,
            format!(
                "holds {} ({} archive), expected {}",
                header.kind.describe(),
                header.kind.name(),
                kind.describe()
            ),
        ));
    }
    if let Some(hash) = expect.mesh_hash
        && hash != header.mesh_hash
    {
        return Err(IoError::invalid(
            path,
            format!(
                "was baked from another mesh (mesh hash {:016x}, this mesh {hash:016x})",
                header.mesh_hash
            ),
        ));
    }
    let mut tensors = Vec::with_capacity(views.len());
    for (name, dtype, view) in views {
        let shape = view.shape().to_vec();
        if shape.first().map(|&n| n as u64) != Some(header.n_items) {
            return Err(IoError::invalid(
                path,
                format!(
                    "tensor {name:?} has shape {shape:?} but the header says {} items",
                    header.n_items
                ),
            ));
        }
        // The container checked that the data length matches the shape and lies within
        // the file, so these allocations are bounded by the file length.
        let data = view.data();
        let data = match dtype {
            "F32" => TensorData::F32(
                data.chunks_exact(4)
                    .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                    .collect(),
            ),
            _ => TensorData::U32(
                data.chunks_exact(4)
                    .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                    .collect(),
            ),
        };
        tensors.push(Tensor {
            name: name.to_owned(),
            shape,
            data,
        });
    }
    Ok(Archive { header, tensors })
}

fn parse_header(path: &Path, text: &str) -> Result<ArchiveHeader, IoError> {
    let bad = |m: String| IoError::invalid(path, format!("archive header: {m}"));
    let mut lines = text.lines();
    let mut field = |key: &str| -> Result<&str, IoError> {
        let line = lines
            .next()
            .ok_or_else(|| bad(format!("missing field {key}")))?;
        line.strip_prefix(key)
            .and_then(|r| r.strip_prefix('='))
            .ok_or_else(|| bad(format!("expected field {key}, found {line:?}")))
    };
    if field("magic")? != MAGIC {
        return Err(bad("wrong magic: not a prt bake archive".into()));
    }
    let kind_name = field("kind")?.to_owned();
    let version: u32 = num(path, "format_version", field("format_version")?)?;
    if version > ARCHIVE_FORMAT_VERSION {
        // Newer files may lay out the rest differently: report the version only.
        let mut h = ArchiveHeader::new(ArchiveKind::TransferVectors);
        h.format_version = version;
        return Ok(h);
    }
    let kind = ArchiveKind::from_name(&kind_name).ok_or_else(|| {
        IoError::unsupported(
            path,
            format!("archive kind {kind_name:?} is unknown to this build"),
        )
    })?;
    let mut h = ArchiveHeader::new(kind);
    h.format_version = version;
    h.n_bands = num(path, "n_bands", field("n_bands")?)?;
    h.n_items = num(path, "n_items", field("n_items")?)?;
    h.first_item = num(path, "first_item", field("first_item")?)?;
    h.n_items_total = num(path, "n_items_total", field("n_items_total")?)?;
    h.seed = num(path, "seed", field("seed")?)?;
    h.n_samples = num(path, "n_samples", field("n_samples")?)?;
    let shard = field("shard")?;
    let (i, n) = shard
        .split_once('/')
        .ok_or_else(|| bad(format!("shard {shard:?} is not i/N")))?;
    h.shard_index = num(path, "shard", i)?;
    h.shard_count = num(path, "shard", n)?;
    let hash = field("mesh_hash")?;
    h.mesh_hash = hash
        .strip_prefix("xxh3:")
        .filter(|x| x.len() == 16)
        .and_then(|x| u64::from_str_radix(x, 16).ok())
        .ok_or_else(|| bad(format!("mesh_hash {hash:?} is not xxh3:<16 hex digits>")))?;
    h.tool_version = field("tool_version")?.to_owned();
    for line in lines {
        let (k, v) = line
            .strip_prefix("param.")
            .and_then(|r| r.split_once('='))
            .ok_or_else(|| bad(format!("unexpected line {line:?}")))?;
        h.params.push((k.to_owned(), v.to_owned()));
    }
    if h.shard_count == 0
        || h.shard_index >= h.shard_count
        || h.first_item
            .checked_add(h.n_items)
            .is_none_or(|e| e > h.n_items_total)
    {
        return Err(bad(format!(
            "shard {}/{} with items {}..+{} of {} is inconsistent",
            h.shard_index, h.shard_count, h.first_item, h.n_items, h.n_items_total
        )));
    }
    Ok(h)
}

fn num<T: std::str::FromStr>(path: &Path, key: &str, v: &str) -> Result<T, IoError> {
    if v.is_empty() || !v.bytes().all(|b| b.is_ascii_digit()) {
        return Err(IoError::invalid(
            path,
            format!("archive header: field {key} = {v:?} is not an unsigned integer"),
        ));
    }
    v.parse().map_err(|_| {
        IoError::invalid(
            path,
            format!("archive header: field {key} = {v:?} is out of range"),
        )
    })
}

/// Joins the shard archives at `paths` (any order) into the archive of the whole bake:
/// every tensor concatenated along axis 0 in shard order, the header of shard `0/1`.
/// The result's bytes equal those of the same bake run in one process.
///
/// Refuses (naming the files) an empty list, archives of different kinds, bakes (any header
/// field other than the shard and its items, or the tensor names, dtypes and row shapes),
/// shard counts, a duplicate shard, a missing shard, and items that do not tile the bake.
pub fn merge_archives(paths: &[PathBuf], expect: &ArchiveExpect) -> Result<Archive, IoError> {
    let first_path = paths
        .first()
        .ok_or_else(|| IoError::invalid(Path::new("-"), "no shard archives to merge"))?;
    let mut parts: Vec<(PathBuf, Archive)> = Vec::with_capacity(paths.len());
    for p in paths {
        let a = read_archive(p, expect)?;
        parts.push((p.clone(), a));
    }
    let (p0, a0) = &parts[0];
    let count = a0.header.shard_count;
    let same_bake = |h: &ArchiveHeader| {
        let strip = |h: &ArchiveHeader| ArchiveHeader {
            n_items: 0,
            first_item: 0,
            shard_index: 0,
            ..h.clone()
        };
        strip(h) == strip(&a0.header)
    };
    let layout = |a: &Archive| -> Vec<(String, &'static str, Vec<usize>)> {
        let mut v: Vec<_> = a
            .tensors
            .iter()
            .map(|t| (t.name.clone(), t.data.dtype_name(), t.shape[1..].to_vec()))
            .collect();
        v.sort();
        v
    };
    let layout0 = layout(a0);
    for (p, a) in &parts[1..] {
        if a.header.kind != a0.header.kind {
            return Err(IoError::invalid(
                p,
                format!(
                    "holds {}, but {} holds {}: cannot merge",
                    a.header.kind.describe(),
                    p0.display(),
                    a0.header.kind.describe()
                ),
            ));
        }
        if a.header.shard_count != count {
            return Err(IoError::invalid(
                p,
                format!(
                    "is shard {}/{}, but {} is shard {}/{count}: shards of different splits",
                    a.header.shard_index,
                    a.header.shard_count,
                    p0.display(),
                    a0.header.shard_index
                ),
            ));
        }
        if !same_bake(&a.header) || layout(a) != layout0 {
            return Err(IoError::invalid(
                p,
                format!(
                    "is a shard of another bake than {} (seed, samples, bands, mesh, parameters or tensors differ)",
                    p0.display()
                ),
            ));
        }
    }
    let mut order: Vec<Option<usize>> = vec![None; count as usize];
    for (k, (p, a)) in parts.iter().enumerate() {
        let i = a.header.shard_index as usize;
        if let Some(j) = order[i] {
            return Err(IoError::invalid(
                p,
                format!("is shard {i}/{count} again (also {})", parts[j].0.display()),
            ));
        }
        order[i] = Some(k);
    }
    let missing: Vec<String> = order
        .iter()
        .enumerate()
        .filter(|(_, o)| o.is_none())
        .map(|(i, _)| format!("{i}/{count}"))
        .collect();
    if !missing.is_empty() {
        return Err(IoError::invalid(
            first_path,
            format!(
                "shard{} {} {} missing: {} of {count} given",
                if missing.len() == 1 { "" } else { "s" },
                missing.join(", "),
                if missing.len() == 1 { "is" } else { "are" },
                parts.len()
            ),
        ));
    }
    let ordered: Vec<&(PathBuf, Archive)> = order.iter().flatten().map(|&k| &parts[k]).collect();
    let mut next = 0u64;
    for (p, a) in &ordered {
        if a.header.first_item != next {
            return Err(IoError::invalid(
                p,
                format!(
                    "starts at item {} but the previous shards end at {next}",
                    a.header.first_item
                ),
            ));
        }
        next += a.header.n_items;
    }
    if next != a0.header.n_items_total {
        return Err(IoError::invalid(
            first_path,
            format!(
                "shards hold {next} items, the bake has {}",
                a0.header.n_items_total
            ),
        ));
    }
    let mut tensors = Vec::new();
    for t0 in &a0.tensors {
        let mut shape = t0.shape.clone();
        shape[0] = next as usize;
        let data = match &t0.data {
            TensorData::F32(_) => TensorData::F32(
                ordered
                    .iter()
                    .flat_map(|(_, a)| match &tensor(a, &t0.name).data {
                        TensorData::F32(v) => v.clone(),
                        TensorData::U32(_) => Vec::new(),
                    })
                    .collect(),
            ),
            TensorData::U32(_) => TensorData::U32(
                ordered
                    .iter()
                    .flat_map(|(_, a)| match &tensor(a, &t0.name).data {
                        TensorData::U32(v) => v.clone(),
                        TensorData::F32(_) => Vec::new(),
                    })
                    .collect(),
            ),
        };
        tensors.push(Tensor {
            name: t0.name.clone(),
            shape,
            data,
        });
    }
    Ok(Archive {
        header: ArchiveHeader {
            n_items: next,
            first_item: 0,
            shard_index: 0,
            shard_count: 1,
            ..a0.header.clone()
        },
        tensors,
    })
}

/// The tensor `name` of `a` (present: layouts were compared).
fn tensor<'a>(a: &'a Archive, name: &str) -> &'a Tensor {
    a.tensors
        .iter()
        .find(|t| t.name == name)
        .unwrap_or(&a.tensors[0])
}

/// Writes a sphere set as JSON, the export of `prt bake spheres --json`:
/// `{"spheres": [[x, y, z, r], ...], "method": ..., "error_outside_volume": E, ...}`.
/// `fields` are extra `(key, value)` numbers; non-finite values are refused (JSON has no NaN).
pub fn write_sphere_json(
    path: &Path,
    spheres: &[[f32; 4]],
    method: &str,
    fields: &[(&str, f64)],
) -> Result<(), IoError> {
    let mut s = String::from("{\n  \"spheres\": [");
    for (i, q) in spheres.iter().enumerate() {
        if q.iter().any(|x| !x.is_finite()) {
            return Err(IoError::invalid(
                path,
                format!("sphere {i} is not finite: {q:?}"),
            ));
        }
        let sep = if i == 0 { "\n    " } else { ",\n    " };
        s.push_str(&format!(
            "{sep}[{:?}, {:?}, {:?}, {:?}]",
            q[0], q[1], q[2], q[3]
        ));
    }
    s.push_str("\n  ],\n  \"method\": ");
    s.push_str(&json_string(method));
    for (k, v) in fields {
        if !v.is_finite() {
            return Err(IoError::invalid(
                path,
                format!("field {k} is {v}: JSON holds finite numbers only"),
            ));
        }
        s.push_str(&format!(",\n  {}: {v:?}", json_string(k)));
    }
    s.push_str("\n}\n");
    crate::write_atomically(path, |w| {
        w.write_all(s.as_bytes()).map_err(|e| IoError::io(path, e))
    })
}

fn json_string(s: &str) -> String {
    let mut o = String::from("\"");
    for c in s.chars() {
        match c {
            '"' => o.push_str("\\\""),
            '\\' => o.push_str("\\\\"),
            c if (c as u32) < 0x20 => o.push_str(&format!("\\u{:04x}", c as u32)),
            c => o.push(c),
        }
    }
    o.push('"');
    o
}
