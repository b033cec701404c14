//! The shadelab pack: the schema shared by the cooker (which writes it) and the player (which
//! memory-maps it). This crate knows nothing of XML or GPUs.
//!
//! # Layout of a `.pack` file
//!
//! ```text
//! offset  size  field
//! 0       8     MAGIC, b"SHDLPACK"
//! 8       4     format version (u32, little endian), FORMAT_VERSION
//! 12      4     flags (reserved, 0)
//! 16      8     archive length in bytes (u64, little endian)
//! 24      32    blake3 hash of the archive bytes
//! 56      8     reserved (0)
//! 64      ...   the rkyv archive of a [`Pack`]
//! ```
//!
//! The header is checked before the archive is touched, so a pack of another version is refused
//! with a message that names the version it found. [`access`] then validates the archive with
//! bytecheck; [`access_trusted`] skips validation, is `unsafe`, and is only sound for bytes whose
//! hash has been checked against the header by [`verify_hash`] (or that this process wrote).
//! [`check_references`] then checks what bytecheck cannot: every index in range, every blob as
//! long as its counts say (see [`check`]), and [`check_ranges`] that every small value (transforms,
//! lights, cameras, materials, bounds) is finite and in range (see [`ranges`]).
//!
//! Bulk data (vertex streams, indices, texture mips) is stored as [`Blob`]s: arrays of 32-bit
//! words, so that every blob starts 4-byte aligned inside the archive and can be handed to the GPU
//! straight from the memory map ([`ArchivedBlob::as_bytes`]).
//!
//! # Conventions
//!
//! Everything is Y up, metres, right-handed (see `docs/SHADING.md`). Matrices are column-major
//! `[f32; 16]`. Node transforms are kept as the COLLADA transform stack in the *source* frame
//! ([`TransformOp`]) so that animation channels can target single elements; the converted local
//! matrix is `axis · L(ops) · axis⁻¹` ([`Pack::axis`], [`local_matrix`]). Vertex data, bounds,
//! light and camera parameters are already converted.

use rkyv::{Archive, Deserialize, Serialize};

pub mod check;
pub mod math;
pub mod ranges;

pub use check::check_references;
pub use math::{local_matrix, IDENTITY};
pub use ranges::check_ranges;

/// First eight bytes of every pack.
pub const MAGIC: [u8; 8] = *b"SHDLPACK";
/// Version of the schema below. Bump on any change to a type in this crate.
pub const FORMAT_VERSION: u32 = 3;
/// Size of the fixed header in front of the archive. A multiple of 16, so the archive is aligned
/// wherever the file is (memory maps are page aligned).
pub const HEADER_LEN: usize = 64;
/// The header's reserved byte ranges (flags, and the tail after the hash): zero in this format
/// version, checked by [`Header::read`], so a damaged or foreign header is refused.
pub const RESERVED: [(usize, usize); 2] = [(12, 16), (56, 64)];
/// Index meaning "none" in `u32` index fields (`Node::parent`, material bindings…).
pub const NONE: u32 = u32::MAX;

/// Errors reading a pack.
#[derive(Debug, thiserror::Error)]
pub enum PackError {
    #[error("not a shadelab pack: {len} bytes is shorter than the {HEADER_LEN}-byte header")]
    TooShort { len: usize },
    #[error("not a shadelab pack: magic is {found:?}, expected \"SHDLPACK\"")]
    BadMagic { found: [u8; 8] },
    #[error("pack format version {found} is not supported (this build reads version {FORMAT_VERSION}); re-cook the scene")]
    Version { found: u32 },
    #[error("truncated pack: header announces {expected} archive bytes, file holds {found}")]
    Truncated { expected: u64, found: u64 },
    #[error(
        "pack archive is not 16-byte aligned in memory (read it with `read_aligned` or map it)"
    )]
    Misaligned,
    #[error("pack archive hash does not match its header: the file is damaged")]
    HashMismatch,
    /// Header bytes that this format version reserves (flags at 12..16, 56..64) are not zero.
    #[error(
        "damaged pack header: reserved bytes {start}..{end} must be zero in format version \
         {FORMAT_VERSION} but hold {found}; re-cook the scene"
    )]
    Reserved {
        start: usize,
        end: usize,
        /// The bytes found, as hex.
        found: String,
    },
    /// bytecheck refused the archive: its structure is damaged. The message is bytecheck's
    /// account of where (which field of which object), never rkyv's "without error information".
    #[error(
        "damaged pack: the archive's structure is invalid ({0}); the file is corrupt or was not \
         written by the cooker, re-cook the scene"
    )]
    Invalid(String),
    /// [`to_bytes`] could not serialise a pack.
    #[error("cannot serialise the pack: {0}")]
    Serialize(String),
}

/// The fixed header in front of the archive.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Header {
    pub version: u32,
    pub archive_len: u64,
    pub archive_hash: [u8; 32],
}

impl Header {
    /// Reads and checks the header: magic, version, the reserved bytes ([`RESERVED`], zero), and
    /// that the archive fits in `bytes`.
    pub fn read(bytes: &[u8]) -> Result<Header, PackError> {
        if bytes.len() < HEADER_LEN {
            return Err(PackError::TooShort { len: bytes.len() });
        }
        let magic: [u8; 8] = bytes[0..8].try_into().unwrap();
        if magic != MAGIC {
            return Err(PackError::BadMagic { found: magic });
        }
        let version = u32::from_le_bytes(bytes[8..12].try_into().unwrap());
        if version != FORMAT_VERSION {
            return Err(PackError::Version { found: version });
        }
        for (start, end) in RESERVED {
            let field = &bytes[start..end];
            if field.iter().any(|&b| b != 0) {
                return Err(PackError::Reserved {
                    start,
                    end,
                    found: field.iter().map(|b| format!("{b:02x}")).collect(),
                });
            }
        }
        let archive_len = u64::from_le_bytes(bytes[16..24].try_into().unwrap());
        let found = (bytes.len() - HEADER_LEN) as u64;
        if archive_len != found {
            return Err(PackError::Truncated {
                expected: archive_len,
                found,
            });
        }
        let archive_hash: [u8; 32] = bytes[24..56].try_into().unwrap();
        Ok(Header {
            version,
            archive_len,
            archive_hash,
        })
    }

    fn to_bytes(self) -> [u8; HEADER_LEN] {
        let mut out = [0u8; HEADER_LEN];
        out[0..8].copy_from_slice(&MAGIC);
        out[8..12].copy_from_slice(&self.version.to_le_bytes());
        out[16..24].copy_from_slice(&self.archive_len.to_le_bytes());
        out[24..56].copy_from_slice(&self.archive_hash);
        out
    }
}

/// Serialises a pack: header followed by the archive. Deterministic: the same pack gives the
/// same bytes.
pub fn to_bytes(pack: &Pack) -> Result<Vec<u8>, PackError> {
    let archive = rkyv::to_bytes::<rkyv::rancor::BoxedError>(pack)
        .map_err(|e| PackError::Serialize(e.to_string()))?;
    let header = Header {
        version: FORMAT_VERSION,
        archive_len: archive.len() as u64,
        archive_hash: hash_bytes(&archive),
    };
    let mut out = Vec::with_capacity(HEADER_LEN + archive.len());
    out.extend_from_slice(&header.to_bytes());
    out.extend_from_slice(&archive);
    Ok(out)
}

/// A serialised pack in a 16-byte-aligned buffer ([`to_aligned_bytes`]).
pub type PackBytes = rkyv::util::AlignedVec<16>;

/// The bytes of [`to_bytes`] in one 16-byte-aligned buffer, built in place: the archive is
/// serialised after room for the header, which is then filled in, so a large pack costs its size
/// once, not twice (the archive, then its copy behind the header). The archive's bytes are those
/// [`to_bytes`] writes: [`HEADER_LEN`] is a multiple of every alignment in the archive, so
/// rkyv pads alike.
pub fn to_aligned_bytes(pack: &Pack) -> Result<PackBytes, PackError> {
    const _: () = assert!(HEADER_LEN.is_multiple_of(16));
    let mut buffer = PackBytes::new();
    buffer.extend_from_slice(&[0u8; HEADER_LEN]);
    let mut buffer = rkyv::api::high::to_bytes_in::<_, rkyv::rancor::BoxedError>(pack, buffer)
        .map_err(|e| PackError::Serialize(e.to_string()))?;
    let archive = &buffer[HEADER_LEN..];
    let header = Header {
        version: FORMAT_VERSION,
        archive_len: archive.len() as u64,
        archive_hash: hash_bytes(archive),
    };
    buffer[..HEADER_LEN].copy_from_slice(&header.to_bytes());
    Ok(buffer)
}

/// Serialises a pack into `out` as the bytes of [`to_aligned_bytes`], streamed: room for the
/// header, then the archive as rkyv produces it (its large pieces hashed on one core while
/// they are written on another), then the header, written last at the start. A pack written
/// this way is never in memory whole, and the writer's I/O overlaps the serialisation (the
/// cooker starts each piece's writeback as it arrives). Returns `out`, positioned at the end.
pub fn write_pack<W: std::io::Write + std::io::Seek + Send>(
    pack: &Pack,
    out: W,
) -> Result<W, PackError> {
    let io = |e: std::io::Error| PackError::Serialize(e.to_string());
    let mut out = HashingWriter {
        inner: out,
        hasher: blake3::Hasher::new(),
        buffer: Vec::with_capacity(HashingWriter::<W>::PIECE),
        len: 0,
    };
    out.inner.write_all(&[0u8; HEADER_LEN]).map_err(io)?;
    let writer = rkyv::ser::writer::IoWriter::new(out);
    let mut out = rkyv::api::high::to_bytes_in::<_, rkyv::rancor::BoxedError>(pack, writer)
        .map_err(|e| PackError::Serialize(e.to_string()))?
        .into_inner();
    out.drain().map_err(io)?;
    let header = Header {
        version: FORMAT_VERSION,
        archive_len: out.len,
        archive_hash: *out.hasher.finalize().as_bytes(),
    };
    let mut inner = out.inner;
    inner.seek(std::io::SeekFrom::Start(0)).map_err(io)?;
    inner.write_all(&header.to_bytes()).map_err(io)?;
    inner
        .seek(std::io::SeekFrom::Start(
            HEADER_LEN as u64 + header.archive_len,
        ))
        .map_err(io)?;
    Ok(inner)
}

/// The archive's bytes on their way to [`write_pack`]'s writer: small writes gathered into
/// pieces, each piece (and each large write) hashed and written side by side.
struct HashingWriter<W> {
    inner: W,
    hasher: blake3::Hasher,
    buffer: Vec<u8>,
    /// Archive bytes so far.
    len: u64,
}

impl<W: std::io::Write + Send> HashingWriter<W> {
    const PIECE: usize = 1 << 20;

    /// Hashes `bytes` and writes them, side by side.
    fn put(hasher: &mut blake3::Hasher, inner: &mut W, bytes: &[u8]) -> std::io::Result<()> {
        let (_, written) = rayon::join(|| hash_more(hasher, bytes), || inner.write_all(bytes));
        written
    }

    /// Writes what is gathered.
    fn drain(&mut self) -> std::io::Result<()> {
        Self::put(&mut self.hasher, &mut self.inner, &self.buffer)?;
        self.buffer.clear();
        Ok(())
    }
}

impl<W: std::io::Write + Send> std::io::Write for HashingWriter<W> {
    fn write(&mut self, bytes: &[u8]) -> std::io::Result<usize> {
        self.len += bytes.len() as u64;
        if self.buffer.len() + bytes.len() <= Self::PIECE {
            self.buffer.extend_from_slice(bytes);
        } else {
            self.drain()?;
            if bytes.len() >= Self::PIECE {
                Self::put(&mut self.hasher, &mut self.inner, bytes)?;
            } else {
                self.buffer.extend_from_slice(bytes);
            }
        }
        Ok(bytes.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.drain()?;
        self.inner.flush()
    }
}

fn archive_slice(bytes: &[u8]) -> Result<&[u8], PackError> {
    Header::read(bytes)?;
    let archive = &bytes[HEADER_LEN..];
    if !(archive.as_ptr() as usize).is_multiple_of(16) {
        return Err(PackError::Misaligned);
    }
    Ok(archive)
}

/// Checks the header, then validates the whole archive. Cost grows with the number of objects
/// in the pack, not with its bulk data: blobs are validated as plain word arrays.
pub fn access(bytes: &[u8]) -> Result<&ArchivedPack, PackError> {
    let archive = archive_slice(bytes)?;
    // `BoxedError`, not `rancor::Error`: in release builds the latter keeps no information
    // ("failed without error information"); the boxed error says which check failed where, and
    // costs an allocation only when the archive is refused.
    rkyv::access::<ArchivedPack, rkyv::rancor::BoxedError>(archive)
        .map_err(|e| PackError::Invalid(e.to_string()))
}

/// Everything the player checks on a pack after its content hash, on bytes anywhere in memory:
/// the header, bytecheck ([`access`]), [`check_references`] and [`check_ranges`]. Bytes that are
/// not 16-byte aligned are copied into an aligned buffer first. The cooker runs this on every
/// pack before writing it, so it never writes one the player refuses; the error is the first
/// check that failed, in the words the player uses (`light 2 "Lamp": color[0] is NaN`).
pub fn check_pack_bytes(bytes: &[u8]) -> Result<(), String> {
    let copy;
    let bytes = if (bytes.as_ptr() as usize).is_multiple_of(16) {
        bytes
    } else {
        let mut v = rkyv::util::AlignedVec::<16>::with_capacity(bytes.len());
        v.extend_from_slice(bytes);
        copy = v;
        &copy[..]
    };
    let pack = access(bytes).map_err(|e| e.to_string())?;
    check_references(pack)?;
    check_ranges(pack)
}

/// Inputs at least this long are hashed on every core ([`hash_bytes`]); below it, threads cost
/// more than they save (blake3's documentation puts the break-even near 128 KiB).
pub const PARALLEL_HASH_BYTES: usize = 1 << 20;

/// The blake3 hash of `bytes`, on every core (rayon) when they are large: the same hash as
/// `blake3::hash`, which the packs and the cooker's keys use.
pub fn hash_bytes(bytes: &[u8]) -> [u8; 32] {
    let mut hasher = blake3::Hasher::new();
    hash_more(&mut hasher, bytes);
    *hasher.finalize().as_bytes()
}

/// Adds `bytes` to `hasher`, on every core when they are large ([`PARALLEL_HASH_BYTES`]).
fn hash_more(hasher: &mut blake3::Hasher, bytes: &[u8]) {
    if bytes.len() >= PARALLEL_HASH_BYTES {
        hasher.update_rayon(bytes);
    } else {
        hasher.update(bytes);
    }
}

/// Checks the archive's blake3 hash against the header.
pub fn verify_hash(bytes: &[u8]) -> Result<(), PackError> {
    verify_hash_in_pieces(bytes, usize::MAX, |_| {})
}

/// [`verify_hash`], hashing the archive `piece` bytes at a time and handing each piece to
/// `done` once it is hashed (the player releases its mapped pages there, so hashing a large
/// pack does not leave it all resident).
pub fn verify_hash_in_pieces(
    bytes: &[u8],
    piece: usize,
    mut done: impl FnMut(&[u8]),
) -> Result<(), PackError> {
    let header = Header::read(bytes)?;
    let mut hasher = blake3::Hasher::new();
    for p in bytes[HEADER_LEN..].chunks(piece.max(1)) {
        hash_more(&mut hasher, p);
        done(p);
    }
    if *hasher.finalize().as_bytes() != header.archive_hash {
        return Err(PackError::HashMismatch);
    }
    Ok(())
}

/// Checks the header only and returns the archive without validating it.
///
/// # Safety
/// The archive bytes must be a valid archive of [`Pack`] of this format version: bytes this
/// process serialised with [`to_bytes`], or bytes whose hash [`verify_hash`] accepted (the hash
/// was written by the cooker over a valid archive). Anything else is undefined behaviour.
pub unsafe fn access_trusted(bytes: &[u8]) -> Result<&ArchivedPack, PackError> {
    let archive = archive_slice(bytes)?;
    // SAFETY: the caller guarantees the archive is valid (see above).
    Ok(unsafe { rkyv::access_unchecked::<ArchivedPack>(archive) })
}

/// Reads a file into a 16-byte aligned buffer, for callers that do not memory-map.
pub fn read_aligned(path: &std::path::Path) -> std::io::Result<rkyv::util::AlignedVec<16>> {
    let bytes = std::fs::read(path)?;
    let mut out = rkyv::util::AlignedVec::<16>::with_capacity(bytes.len());
    out.extend_from_slice(&bytes);
    Ok(out)
}

/// Bulk bytes stored as little-endian 32-bit words, so they are 4-byte aligned in the archive.
/// `len` is the length in bytes (the last word may be padded with zeros).
#[derive(Archive, Serialize, Deserialize, Debug, Clone, PartialEq, Default)]
pub struct Blob {
    pub words: Vec<u32>,
    pub len: u32,
}

impl Blob {
    /// Copies `bytes` into a blob (padding to a whole word).
    pub fn from_bytes(bytes: &[u8]) -> Blob {
        let mut words = vec![0u32; bytes.len().div_ceil(4)];
        for (w, chunk) in words.iter_mut().zip(bytes.chunks(4)) {
            let mut b = [0u8; 4];
            b[..chunk.len()].copy_from_slice(chunk);
            *w = u32::from_le_bytes(b);
        }
        Blob {
            words,
            len: bytes.len() as u32,
        }
    }

    /// Blob of little-endian f32s.
    pub fn from_f32s(values: &[f32]) -> Blob {
        Blob {
            words: values.iter().map(|v| v.to_bits()).collect(),
            len: (values.len() * 4) as u32,
        }
    }

    /// Blob of little-endian f32 tuples (positions, normals, ...), taking over their memory
    /// instead of copying it: the same blob as [`Blob::from_f32s`] of the flattened values.
    pub fn from_f32_vec<const N: usize>(values: Vec<[f32; N]>) -> Blob
    where
        [f32; N]: bytemuck::Pod,
    {
        let len = (values.len() * N * 4) as u32;
        // Each word is an f32's bits, as `f32::to_bits` gives them (rkyv stores the words
        // little-endian). The cast cannot fail ([f32; N] and u32 share their alignment, and
        // both lengths are whole words); were it to, the copy gives the same blob.
        match bytemuck::allocation::try_cast_vec::<[f32; N], u32>(values) {
            Ok(words) => Blob { words, len },
            Err((_, values)) => Blob::from_f32s(values.as_flattened()),
        }
    }

    /// The bytes (little endian).
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut out: Vec<u8> = self.words.iter().flat_map(|w| w.to_le_bytes()).collect();
        out.truncate(self.len as usize);
        out
    }
}

impl ArchivedBlob {
    /// The stored bytes, borrowed from the archive (zero-copy).
    pub fn as_bytes(&self) -> &[u8] {
        let words = self.words.as_slice();
        // SAFETY: archived u32 words are plain 4-byte integers without padding (rkyv's `u32_le`
        // under the default little-endian format), so their memory is `words.len() * 4`
        // initialised bytes, valid for the lifetime of `self`.
        let all =
            unsafe { std::slice::from_raw_parts(words.as_ptr() as *const u8, size_of_val(words)) };
        &all[..(self.len.to_native() as usize).min(all.len())]
    }

    /// Reads the bytes as f32s (copying, for CPU-side checks; the GPU path uses `as_bytes`).
    pub fn to_f32s(&self) -> Vec<f32> {
        self.words
            .iter()
            .map(|w| f32::from_bits(w.to_native()))
            .collect()
    }
}

/// An axis-aligned box. Empty when `min > max` on any axis.
#[derive(Archive, Serialize, Deserialize, Debug, Clone, Copy, PartialEq)]
pub struct Aabb {
    pub min: [f32; 3],
    pub max: [f32; 3],
}

impl Aabb {
    pub const EMPTY: Aabb = Aabb {
        min: [f32::INFINITY; 3],
        max: [f32::NEG_INFINITY; 3],
    };

    #[inline]
    pub fn is_empty(&self) -> bool {
        (0..3).any(|i| self.min[i] > self.max[i])
    }

    #[inline]
    pub fn extend(&mut self, p: [f32; 3]) {
        for (i, v) in p.into_iter().enumerate() {
            self.min[i] = self.min[i].min(v);
            self.max[i] = self.max[i].max(v);
        }
    }

    #[inline]
    pub fn union(&self, other: &Aabb) -> Aabb {
        let mut out = *self;
        if !other.is_empty() {
            out.extend(other.min);
            out.extend(other.max);
        }
        out
    }

    /// Length of the diagonal (0 for an empty box).
    pub fn diagonal(&self) -> f32 {
        if self.is_empty() {
            return 0.0;
        }
        (0..3)
            .map(|i| (self.max[i] - self.min[i]).powi(2))
            .sum::<f32>()
            .sqrt()
    }
}

impl ArchivedAabb {
    pub fn get(&self) -> Aabb {
        Aabb {
            min: self.min.map(|v| v.to_native()),
            max: self.max.map(|v| v.to_native()),
        }
    }
}

/// The scene features a pack calls for, so the player compiles and draws only those.
pub mod features {
    pub const DIFFUSE_TEXTURE: u32 = 1 << 0;
    pub const SPECULAR_TEXTURE: u32 = 1 << 1;
    pub const EMISSION_TEXTURE: u32 = 1 << 2;
    pub const NORMAL_MAP: u32 = 1 << 3;
    pub const SPECULAR: u32 = 1 << 4;
    pub const EMISSION: u32 = 1 << 5;
    pub const TRANSPARENCY: u32 = 1 << 6;
    pub const AMBIENT_LIGHT: u32 = 1 << 7;
    pub const DIRECTIONAL_LIGHT: u32 = 1 << 8;
    pub const POINT_LIGHT: u32 = 1 << 9;
    pub const SPOT_LIGHT: u32 = 1 << 10;
    pub const ANIMATION: u32 = 1 << 11;
    /// A material draws with its mesh's vertex colours ([`super::material_features::VERTEX_COLOR`]).
    pub const VERTEX_COLOR: u32 = 1 << 12;
    /// A material is alpha-tested ([`super::material_features::ALPHA_TEST`]).
    pub const ALPHA_TEST: u32 = 1 << 13;

    /// Names of the bits, in bit order, for reports.
    pub const NAMES: [&str; 14] = [
        "diffuse_texture",
        "specular_texture",
        "emission_texture",
        "normal_map",
        "specular",
        "emission",
        "transparency",
        "ambient_light",
        "directional_light",
        "point_light",
        "spot_light",
        "animation",
        "vertex_color",
        "alpha_test",
    ];
}

/// What one material calls for ([`Material::features`]), so a pack says per material which
/// effects it uses (`player info` lists them).
pub mod material_features {
    pub const DIFFUSE_TEXTURE: u32 = 1 << 0;
    pub const SPECULAR_TEXTURE: u32 = 1 << 1;
    pub const EMISSION_TEXTURE: u32 = 1 << 2;
    pub const NORMAL_MAP: u32 = 1 << 3;
    /// A non-black emission colour, or an emission texture.
    pub const EMISSION: u32 = 1 << 4;
    /// Opacity below 1.
    pub const TRANSPARENCY: u32 = 1 << 5;
    /// Alpha test (cutout): the diffuse texture's alpha is (nearly) only 0 or 1 and the
    /// material is otherwise opaque; fragments whose diffuse alpha is below [`ALPHA_CUTOFF`]
    /// are discarded in the opaque passes instead of being blended (the cooker's rule:
    /// `cooker/src/alpha.rs`).
    pub const ALPHA_TEST: u32 = 1 << 6;
    /// The material is bound to a primitive with a `COLOR` input: its diffuse colour (and,
    /// when it is transparent, its opacity) is multiplied by the mesh's vertex colour
    /// ([`Mesh::colors`](super::Mesh::colors)).
    pub const VERTEX_COLOR: u32 = 1 << 7;

    /// The alpha-test threshold: a fragment of an [`ALPHA_TEST`] material whose sampled
    /// diffuse alpha is below it is discarded.
    pub const ALPHA_CUTOFF: f32 = 0.5;

    /// Names of the bits, in bit order (`player info`'s names).
    pub const NAMES: [&str; 8] = [
        "diffuse_map",
        "specular_map",
        "emission_map",
        "normal_map",
        "emission",
        "transparency",
        "alpha_test",
        "vertex_color",
    ];
}

/// A cooked scene.
#[derive(Archive, Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct Pack {
    /// File name of the source `.dae`.
    pub source_name: String,
    /// The blake3 cache key of the cook (inputs, settings, versions) that names the pack file.
    pub source_hash: [u8; 32],
    /// `CARGO_PKG_VERSION` of the cooker that wrote it.
    pub cooker_version: String,
    /// Source-to-pack frame conversion (up axis and unit), column-major. Applied to node
    /// transforms as `axis · L · axis⁻¹`; already applied to everything else.
    pub axis: [f32; 16],
    pub meshes: Vec<Mesh>,
    pub materials: Vec<Material>,
    pub textures: Vec<Texture>,
    /// Nodes in document order; a parent always comes before its children.
    pub nodes: Vec<Node>,
    pub mesh_instances: Vec<MeshInstance>,
    /// Instantiated lights (one entry per `<instance_light>`).
    pub lights: Vec<Light>,
    /// Instantiated cameras (one entry per `<instance_camera>`), in document order.
    pub cameras: Vec<Camera>,
    pub animations: Vec<AnimationChannel>,
    /// Bounds of all mesh instances in world space (rest pose), metres.
    pub world_aabb: Aabb,
    /// Bit set of [`features`].
    pub features: u32,
    /// Warnings the cooker issued (unsupported elements, missing textures…).
    pub warnings: Vec<String>,
}

/// Which optional vertex streams a mesh has.
#[derive(Archive, Serialize, Deserialize, Debug, Clone, Copy, PartialEq, Eq)]
#[rkyv(derive(Debug, PartialEq, Eq))]
pub enum IndexFormat {
    U16,
    U32,
}

/// A consolidated mesh: welded, optimised, with one index range per material symbol.
/// Streams are separate (non-interleaved) so a depth or G-buffer pass can bind only what it reads.
#[derive(Archive, Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct Mesh {
    /// The COLLADA `<geometry>` id.
    pub name: String,
    pub vertex_count: u32,
    /// `[f32; 3]` per vertex, metres, mesh space.
    pub positions: Blob,
    /// `[f32; 3]` per vertex, unit length.
    pub normals: Blob,
    /// `[f32; 4]` per vertex (MikkTSpace; w is the bitangent sign), only when a material of
    /// the mesh has a normal map.
    pub tangents: Option<Blob>,
    /// `[f32; 2]` per vertex, only when a material of the mesh has a texture.
    pub uvs: Option<Blob>,
    /// `[f32; 4]` per vertex, linear RGBA (alpha 1 for an RGB `COLOR` source), only when a
    /// material of the mesh uses vertex colours (`material_features::VERTEX_COLOR`).
    pub colors: Option<Blob>,
    pub index_format: IndexFormat,
    pub index_count: u32,
    /// Triangle list, counter-clockwise front faces.
    pub indices: Blob,
    pub submeshes: Vec<Submesh>,
    /// Mesh-space bounds.
    pub aabb: Aabb,
}

/// A range of a mesh's index buffer drawn with one material.
#[derive(Archive, Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct Submesh {
    pub first_index: u32,
    pub index_count: u32,
    /// The `material` symbol of the primitive, bound per instance.
    pub material_symbol: String,
    pub aabb: Aabb,
}

#[derive(Archive, Serialize, Deserialize, Debug, Clone, Copy, PartialEq, Eq)]
#[rkyv(derive(Debug, PartialEq, Eq))]
pub enum ShadingModel {
    Constant,
    Lambert,
    Phong,
    Blinn,
}

/// A material slot: a linear colour, or a texture that stands for it.
#[derive(Archive, Serialize, Deserialize, Debug, Clone, Copy, PartialEq)]
pub struct Slot {
    /// Linear RGBA colour (used when there is no texture).
    pub color: [f32; 4],
    /// Index into `Pack::textures`, or [`NONE`].
    pub texture: u32,
}

/// A profile_COMMON material, resolved to the terms of docs/SHADING.md.
#[derive(Archive, Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct Material {
    /// The COLLADA `<material>` id (or `"default"` for the cooker's fallback material).
    pub name: String,
    pub model: ShadingModel,
    pub emission: Slot,
    pub diffuse: Slot,
    pub specular: Slot,
    /// Blinn–Phong exponent s.
    pub shininess: f32,
    /// Index into `Pack::textures` of a tangent-space normal map, or [`NONE`].
    pub normal_map: u32,
    /// Opacity in [0, 1] from `<transparent>`/`<transparency>`; 1 is opaque.
    pub opacity: f32,
    pub double_sided: bool,
    /// Bit set of [`material_features`]: what the slots above call for
    /// ([`Material::slot_features`], written by the cooker).
    pub features: u32,
}

impl Material {
    /// The material with [`features`](Self::features) set from its slots.
    pub fn with_slot_features(mut self) -> Material {
        self.features = self.slot_features();
        self
    }

    /// The [`material_features`] of the slots: textures, normal map, emission, transparency
    /// (not alpha test or vertex colour, which the cooker decides from the texture's texels
    /// and the geometry the material is bound to).
    pub fn slot_features(&self) -> u32 {
        use material_features as f;
        let lit = |c: [f32; 4]| c[..3].iter().any(|&v| v > 0.0);
        [
            (self.diffuse.texture != NONE, f::DIFFUSE_TEXTURE),
            (self.specular.texture != NONE, f::SPECULAR_TEXTURE),
            (self.emission.texture != NONE, f::EMISSION_TEXTURE),
            (self.normal_map != NONE, f::NORMAL_MAP),
            (
                self.emission.texture != NONE || lit(self.emission.color),
                f::EMISSION,
            ),
            (self.opacity < 1.0, f::TRANSPARENCY),
        ]
        .into_iter()
        .filter(|(on, _)| *on)
        .fold(0, |bits, (_, b)| bits | b)
    }
}

#[derive(Archive, Serialize, Deserialize, Debug, Clone, Copy, PartialEq, Eq)]
#[rkyv(derive(Debug, PartialEq, Eq))]
pub enum TextureFormat {
    /// BC7, sRGB colour.
    Bc7Srgb,
    /// BC5, two linear channels (normal map X and Y; Z is reconstructed).
    Bc5Unorm,
    /// Uncompressed RGBA8 sRGB (placeholders and textures too small to compress).
    Rgba8Srgb,
    /// Uncompressed RGBA8 linear.
    Rgba8Unorm,
}

#[derive(Archive, Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct Mip {
    pub width: u32,
    pub height: u32,
    pub data: Blob,
}

#[derive(Archive, Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct Texture {
    /// The COLLADA `<image>` id.
    pub name: String,
    /// The image URI as written in the file.
    pub uri: String,
    pub width: u32,
    pub height: u32,
    pub format: TextureFormat,
    /// Mip chain, largest first.
    pub mips: Vec<Mip>,
    /// True when the image was missing or undecodable and a placeholder stands in.
    pub placeholder: bool,
}

/// One element of a COLLADA transform stack, in the source frame. Angles in degrees.
#[derive(Archive, Serialize, Deserialize, Debug, Clone, PartialEq)]
pub enum TransformOp {
    Translate([f32; 3]),
    /// Axis x, y, z and angle in degrees.
    Rotate([f32; 4]),
    Scale([f32; 3]),
    /// Column-major (COLLADA writes row-major; the cooker transposes).
    Matrix([f32; 16]),
    /// Eye, interest, up.
    Lookat([f32; 9]),
    /// Angle in degrees, rotation axis, translation axis.
    Skew([f32; 7]),
}

#[derive(Archive, Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct Node {
    /// The COLLADA node id (or name when it has no id).
    pub name: String,
    /// Index of the parent node, or [`NONE`] for a root.
    pub parent: u32,
    /// The transform stack, outermost first, in the source frame.
    pub ops: Vec<TransformOp>,
}

#[derive(Archive, Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct MeshInstance {
    pub node: u32,
    pub mesh: u32,
    /// Material index per submesh (always valid: unbound symbols get the default material).
    pub materials: Vec<u32>,
    /// World-space bounds in the rest pose.
    pub world_aabb: Aabb,
}

#[derive(Archive, Serialize, Deserialize, Debug, Clone, Copy, PartialEq, Eq)]
#[rkyv(derive(Debug, PartialEq, Eq))]
pub enum LightKind {
    Ambient,
    Directional,
    Point,
    Spot,
}

#[derive(Archive, Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct Light {
    /// The COLLADA `<light>` id.
    pub name: String,
    pub node: u32,
    pub kind: LightKind,
    /// Linear RGB.
    pub color: [f32; 3],
    pub constant_attenuation: f32,
    /// Per metre (converted from the file's unit).
    pub linear_attenuation: f32,
    /// Per square metre (converted from the file's unit).
    pub quadratic_attenuation: f32,
    /// Full cone angle θ in degrees (spot lights).
    pub falloff_angle: f32,
    pub falloff_exponent: f32,
    /// Radius of the light's bounded volume in metres (docs/SHADING.md); 0 for a light
    /// without falloff, which has no finite radius (window 1, never culled).
    pub radius: f32,
    /// Direction the light shines in node-local (converted) space: the source −Z.
    pub direction: [f32; 3],
}

#[derive(Archive, Serialize, Deserialize, Debug, Clone, PartialEq)]
pub enum Projection {
    /// Full angles in degrees, either may be missing; aspect ratio if the file gives one.
    Perspective {
        yfov: Option<f32>,
        xfov: Option<f32>,
        aspect: Option<f32>,
    },
    /// Half-extents in metres.
    Orthographic {
        xmag: Option<f32>,
        ymag: Option<f32>,
        aspect: Option<f32>,
    },
}

#[derive(Archive, Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct Camera {
    /// The COLLADA `<camera>` id.
    pub name: String,
    pub node: u32,
    pub projection: Projection,
    /// Metres.
    pub znear: f32,
    pub zfar: f32,
    /// View direction in node-local (converted) space: the source −Z.
    pub forward: [f32; 3],
    /// Up in node-local (converted) space: the source +Y.
    pub up: [f32; 3],
}

/// A sampled animation curve driving one transform op of a node (or one of its elements).
#[derive(Archive, Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct AnimationChannel {
    pub node: u32,
    /// Index into the node's `ops`.
    pub op: u32,
    /// Element of the op's value array (`Translate` x/y/z = 0/1/2, `Rotate` angle = 3,
    /// `Matrix` column-major index), or [`NONE`] when the channel writes the whole value.
    pub element: u32,
    /// Key times in seconds, ascending.
    pub times: Vec<f32>,
    /// `times.len() * stride` values, in the source frame and unit.
    pub values: Vec<f32>,
    pub stride: u32,
    /// Step interpolation (hold) instead of linear. Curves are resampled to linear by the cooker.
    pub step: bool,
}

/// PSNR in dB of the first `channels` channels of two RGBA8 buffers of the same size
/// (infinite when they are equal): the player's image comparison and the cooker's texture
/// report share it.
pub fn psnr_rgba8(a: &[u8], b: &[u8], channels: usize) -> f64 {
    let (mut se, mut n) = (0f64, 0usize);
    for (p, q) in a.chunks_exact(4).zip(b.chunks_exact(4)) {
        for k in 0..channels.min(4) {
            let d = p[k] as f64 - q[k] as f64;
            se += d * d;
            n += 1;
        }
    }
    let mse = se / n.max(1) as f64;
    if mse == 0.0 {
        f64::INFINITY
    } else {
        10.0 * (255.0 * 255.0 / mse).log10()
    }
}

/// A byte count for people: "812 B", "24.6 KiB", "53.4 MiB", "1.25 GiB" (never "0.00 MiB").
pub fn size(bytes: u64) -> String {
    const KIB: f64 = 1024.0;
    let b = bytes as f64;
    if bytes < 1024 {
        format!("{bytes} B")
    } else if b < KIB * KIB {
        format!("{:.1} KiB", b / KIB)
    } else if b < KIB * KIB * KIB {
        format!("{:.1} MiB", b / (KIB * KIB))
    } else {
        format!("{:.2} GiB", b / (KIB * KIB * KIB))
    }
}

/// `n` and the noun, singular for 1 and plural otherwise: `count(1, "scene", "scenes")` is
/// "1 scene". For the binaries' messages.
pub fn count(n: impl Into<u64>, singular: &str, plural: &str) -> String {
    let n = n.into();
    format!("{n} {}", if n == 1 { singular } else { plural })
}

#[cfg(test)]
mod tests {

    #[test]
    fn sizes_pick_their_unit() {
        assert_eq!(size(812), "812 B");
        assert_eq!(size(25_190), "24.6 KiB");
        assert_eq!(size(56_039_912), "53.4 MiB");
        assert_eq!(size(3 << 30), "3.00 GiB");
    }

    #[test]
    fn counts_are_singular_for_one() {
        assert_eq!(count(1u32, "scene", "scenes"), "1 scene");
        assert_eq!(count(0u32, "scene", "scenes"), "0 scenes");
        assert_eq!(count(2u64, "channel", "channels"), "2 channels");
    }

    use super::*;

    #[test]
    fn a_blob_of_tuples_is_the_blob_of_their_values() {
        // Spare capacity, -0.0, a NaN payload and a denormal: the words are the bits.
        let mut points = Vec::with_capacity(7);
        points.extend([
            [1.5f32, -0.0, 3.0],
            [f32::from_bits(0x7fc0_1234), 1e-40, -7.25],
        ]);
        let flat: Vec<f32> = points.as_flattened().to_vec();
        let blob = Blob::from_f32_vec(points);
        assert_eq!(blob, Blob::from_f32s(&flat));
        assert_eq!(blob.len, 24);
        let uvs = vec![[0.25f32, 0.75]; 3];
        assert_eq!(
            Blob::from_f32_vec(uvs),
            Blob::from_f32s(&[0.25, 0.75].repeat(3))
        );
        assert_eq!(
            Blob::from_f32_vec(Vec::<[f32; 4]>::new()),
            Blob::from_f32s(&[])
        );
    }

    fn sample() -> Pack {
        Pack {
            source_name: "a.dae".into(),
            source_hash: [7; 32],
            cooker_version: "0".into(),
            axis: IDENTITY,
            meshes: vec![Mesh {
                name: "m".into(),
                vertex_count: 3,
                positions: Blob::from_f32s(&[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0]),
                normals: Blob::from_f32s(&[0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0]),
                tangents: None,
                uvs: None,
                colors: None,
                index_format: IndexFormat::U16,
                index_count: 3,
                indices: Blob::from_bytes(&[0, 0, 1, 0, 2, 0]),
                submeshes: vec![],
                aabb: Aabb {
                    min: [0.0; 3],
                    max: [1.0, 1.0, 0.0],
                },
            }],
            materials: vec![],
            textures: vec![],
            nodes: vec![],
            mesh_instances: vec![],
            lights: vec![],
            cameras: vec![],
            animations: vec![],
            world_aabb: Aabb::EMPTY,
            features: 0,
            warnings: vec![],
        }
    }

    fn aligned(bytes: &[u8]) -> rkyv::util::AlignedVec<16> {
        let mut v = rkyv::util::AlignedVec::<16>::new();
        v.extend_from_slice(bytes);
        v
    }

    // Issue 10: what the cooker runs before writing a pack, at any address (a `Vec<u8>` need not
    // be 16-byte aligned: the bytes are copied then).
    #[test]
    fn check_pack_bytes_runs_the_players_checks_at_any_address() {
        let good = to_bytes(&sample()).unwrap();
        let mut buf = vec![0u8; good.len() + 16];
        let k = (1..16)
            .find(|k| !(buf.as_ptr() as usize + k).is_multiple_of(16))
            .unwrap();
        buf[k..k + good.len()].copy_from_slice(&good);
        let misaligned = &buf[k..k + good.len()];
        assert!(access(misaligned).is_err(), "access itself needs alignment");
        check_pack_bytes(misaligned).unwrap();
        check_pack_bytes(&good).unwrap();
        let mut bad = sample();
        bad.meshes[0].aabb.max[1] = f32::NAN;
        let err = check_pack_bytes(&to_bytes(&bad).unwrap()).unwrap_err();
        assert_eq!(err, "mesh 0 \"m\": bounds max[1] is NaN");
        let mut refs = sample();
        refs.meshes[0].index_count = 6;
        assert!(check_pack_bytes(&to_bytes(&refs).unwrap()).is_err());
    }

    #[test]
    fn a_streamed_pack_is_the_pack_in_memory() {
        // Small, and with blobs larger than a piece, so both paths of the writer run, and
        // with small writes gathered around the large ones.
        let mut big = sample();
        let words: Vec<u32> = (0..700_000u32)
            .map(|i| i.wrapping_mul(2_654_435_761))
            .collect();
        big.meshes[0].positions = Blob {
            len: (words.len() * 4) as u32,
            words: words.clone(),
        };
        big.meshes.push(big.meshes[0].clone());
        big.meshes[1].name = "n".repeat(3000);
        big.meshes[1].normals.words = words[..300_001].to_vec();
        for pack in [sample(), big] {
            let mut out = std::io::Cursor::new(vec![0xAAu8; 7]);
            let out = write_pack(&pack, &mut out).unwrap().get_ref().clone();
            let expected = to_aligned_bytes(&pack).unwrap();
            assert_eq!(out.len(), expected.len());
            assert!(out[..] == expected[..], "the streamed bytes differ");
            verify_hash(&aligned(&out)).unwrap();
        }
    }

    #[test]
    fn round_trip_and_zero_copy_bytes() {
        let bytes = aligned(&to_bytes(&sample()).unwrap());
        verify_hash(&bytes).unwrap();
        let pack = access(&bytes).unwrap();
        assert_eq!(pack.meshes[0].vertex_count.to_native(), 3);
        assert_eq!(pack.meshes[0].indices.as_bytes(), &[0, 0, 1, 0, 2, 0]);
        let p = pack.meshes[0].positions.as_bytes();
        assert_eq!(p.len(), 36);
        assert_eq!(f32::from_le_bytes(p[12..16].try_into().unwrap()), 1.0);
        // The blob lies inside the archive: zero-copy.
        let range = bytes.as_ptr_range();
        assert!(range.contains(&p.as_ptr()));
    }

    #[test]
    fn deterministic() {
        assert_eq!(to_bytes(&sample()).unwrap(), to_bytes(&sample()).unwrap());
    }

    #[test]
    fn refuses_foreign_truncated_and_other_versions() {
        let good = to_bytes(&sample()).unwrap();
        assert!(matches!(
            access(&aligned(&good[..10])),
            Err(PackError::TooShort { .. })
        ));
        let mut foreign = good.clone();
        foreign[0] = b'X';
        assert!(matches!(
            access(&aligned(&foreign)),
            Err(PackError::BadMagic { .. })
        ));
        let mut old = good.clone();
        old[8] = 99;
        let err = access(&aligned(&old)).err().expect("version 99 refused");
        assert!(err.to_string().contains("version 99"), "{err}");
        assert!(matches!(
            access(&aligned(&good[..good.len() - 1])),
            Err(PackError::Truncated { .. })
        ));
        let mut damaged = good.clone();
        let n = damaged.len();
        damaged[n - 5] ^= 0xff;
        assert!(matches!(
            verify_hash(&aligned(&damaged)),
            Err(PackError::HashMismatch)
        ));
    }

    // Issue 10: the reserved header bytes are checked.
    #[test]
    fn reserved_header_bytes_must_be_zero() {
        let good = to_bytes(&sample()).unwrap();
        for at in [12, 15, 56, 63] {
            let mut bad = good.clone();
            bad[at] = 0x01;
            let err = access(&aligned(&bad)).err().expect("refused");
            assert!(matches!(err, PackError::Reserved { .. }), "{at}: {err}");
            let text = err.to_string();
            assert!(
                text.contains("reserved bytes") && text.contains("re-cook"),
                "{text}"
            );
            assert!(Header::read(&bad).is_err());
        }
    }

    // Issue 10: a bytecheck refusal says what is wrong, never rkyv's "without error information".
    #[test]
    fn structural_damage_is_described() {
        let good = to_bytes(&sample()).unwrap();
        let mut described = 0;
        for i in HEADER_LEN..good.len() {
            let mut bad = good.clone();
            bad[i] ^= 0xff;
            if let Err(e) = access(&aligned(&bad)) {
                let text = e.to_string();
                assert!(!text.contains("without error information"), "{text}");
                assert!(text.starts_with("damaged pack"), "{text}");
                described += 1;
            }
        }
        assert!(described > 0, "some flips must break the structure");
    }

    #[test]
    fn garbage_archive_is_an_error_not_a_crash() {
        let good = to_bytes(&sample()).unwrap();
        for i in (HEADER_LEN..good.len()).step_by(7) {
            let mut bad = good.clone();
            bad[i] = bad[i].wrapping_add(0x55);
            let _ = access(&aligned(&bad)); // must not panic
        }
    }
}
