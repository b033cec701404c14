//! Opening a pack: memory map, header check, content hash, one validation, range checks,
//! zero-copy upload.
//!
//! The order is fixed:
//!
//! 1. **map** the file read-only ([`memmap2`]); nothing is read into memory.
//! 2. **header**: [`shadelab_format::Header::read`] checks magic, version and length before the
//!    archive is touched, so a foreign, truncated or old pack is refused with a message that
//!    says which.
//! 3. **hash**: the archive's blake3 hash is compared with the one the cooker wrote in the
//!    header ([`shadelab_format::verify_hash_in_pieces`]), so nothing of a pack damaged or
//!    edited after cooking reaches the GPU: bytecheck alone accepts most changes to the bulk
//!    data (a vertex position, a normal, a texel) and many to the objects. Hashing reads every
//!    page of the map; it goes [`UPLOAD_CHUNK`] bytes at a time and releases each piece's pages
//!    after hashing it ([`PackFile::release`]), so the map's resident share stays at one piece
//!    instead of the pack's size (the file stays in the page cache, and the upload faults the
//!    pages back in from there). This is the one step that reads the bulk data; its cost is
//!    reported beside map and validate ([`OpenTimings::hash`], `player PACK --measure-load`).
//!    [`OpenOptions::verify_hash`] `false` skips it, for measuring the zero-copy path alone
//!    (`--no-verify-hash`); the default verifies.
//! 4. **validate** once with [`shadelab_format::access`] (bytecheck over the object graph; the
//!    bulk blobs are word arrays, so the cost follows the object count, not the bulk size), then
//!    [`check_references`] (in `shadelab_format`, where the pack fuzz target covers it): every
//!    index the rest of the player follows (parents, meshes, materials, textures, nodes,
//!    animation targets) is in range, every blob is as long as its counts say, every submesh
//!    range lies inside its index buffer, every mip is the size its format and extent demand.
//!    After this, no code of the player indexes out of bounds on a pack's word.
//! 5. **range checks** ([`check_ranges`], in `shadelab_format` beside the references): every
//!    small value the player reads (node transforms, the unit / up-axis matrix, light, camera
//!    and material values, bounds, animation keys) is finite and in range, positions within
//!    ±1e8 m. These run whatever the options say: they cost one pass over the objects, and a
//!    NaN there is not caught by the hash when the cooker wrote it. A pack that fails is
//!    refused with the file, the element and the field (`light 2 "Lamp": color[0] is NaN`).
//! 6. **upload** ([`upload_mesh`], [`upload_texture`]): vertex streams, indices and texture mips
//!    go from the map to wgpu (`ArchivedBlob::as_bytes`, borrowed from the mapped pages) with no
//!    intermediate `Vec`. A buffer is created mapped and filled in [`UPLOAD_CHUNK`] pieces; on an
//!    adapter whose memory is the host's (a CPU driver such as lavapipe, an integrated GPU) the
//!    context requests `MAPPABLE_PRIMARY_BUFFERS` and the pieces are written into the buffer's
//!    own memory, with no staging copy at all; elsewhere wgpu stages them. Texture mips go
//!    through `queue.write_texture` (wgpu's staging, the one copy a tiled texture needs).
//!    When the upload is given the [`PackFile`], every piece's pages are released from this
//!    process after the copy ([`PackFile::release`]), so the map's resident share stays at a
//!    chunk instead of growing to the pack's size.
//!
//! What the checks do not cover with `--no-verify-hash`: the bulk data (vertex values, texels,
//! index values) is then whatever the file holds. The *values* inside index buffers are never
//! compared with the vertex count (that would read the bulk data). wgpu runs Vulkan with robust
//! buffer access, so an out-of-range index reads zeros or a clamped vertex; it cannot read
//! outside the buffer.
//!
//! The player's binaries set the process-wide default of [`PackFile::open`] once at start-up
//! from `--no-verify-hash` ([`set_verify_hash_default`]), so every command and the window
//! honour it; code that needs a fixed behaviour calls [`PackFile::open_with`].

use std::fmt;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use shadelab_format::{
    self as format, check_ranges, check_references, ArchivedBlob, ArchivedIndexFormat,
    ArchivedMesh, ArchivedPack, ArchivedTexture, ArchivedTextureFormat,
};

/// The piece of a blob copied (and whose mapped pages are released) at a time during upload.
pub const UPLOAD_CHUNK: usize = 4 << 20;

/// Why a pack could not be opened. Every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum PackOpenError {
    #[error("{path}: cannot read the pack: {cause}")]
    Io {
        path: PathBuf,
        cause: std::io::Error,
    },
    #[error("{path}: {cause}")]
    Format {
        path: PathBuf,
        cause: format::PackError,
    },
    #[error("{path}: pack is inconsistent: {what}")]
    Inconsistent { path: PathBuf, what: String },
    #[error("{path}: the pack's content hash does not match its header: the file was damaged or changed after cooking; re-cook it (--no-verify-hash skips this check)")]
    HashMismatch { path: PathBuf },
    #[error("{path}: pack holds a value out of range: {what}")]
    OutOfRange { path: PathBuf, what: String },
}

/// How a pack is opened.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct OpenOptions {
    /// Compare the archive's blake3 hash with the header's (step 3 of the module doc). The
    /// range checks run either way.
    pub verify_hash: bool,
}

impl Default for OpenOptions {
    /// Verifies the hash.
    fn default() -> Self {
        OpenOptions { verify_hash: true }
    }
}

/// The process-wide default of [`PackFile::open`]: verify unless a binary was given
/// `--no-verify-hash`.
static VERIFY_HASH: AtomicBool = AtomicBool::new(true);

/// Sets whether [`PackFile::open`] verifies the content hash in this process (the binaries
/// call it once, before opening any pack, from `--no-verify-hash`).
pub fn set_verify_hash_default(verify: bool) {
    VERIFY_HASH.store(verify, Ordering::Relaxed);
}

impl OpenOptions {
    /// The options [`PackFile::open`] uses: [`set_verify_hash_default`]'s, verifying unless
    /// told otherwise.
    pub fn process_default() -> OpenOptions {
        OpenOptions {
            verify_hash: VERIFY_HASH.load(Ordering::Relaxed),
        }
    }
}

/// How long opening took, by step.
#[derive(Debug, Clone, Copy, Default)]
pub struct OpenTimings {
    /// `open` + `mmap` of the file.
    pub map: Duration,
    /// The content hash; `None` when it was skipped ([`OpenOptions::verify_hash`]).
    pub hash: Option<Duration>,
    /// Header check, bytecheck validation, [`check_references`] and [`check_ranges`].
    pub validate: Duration,
}

/// A pack memory-mapped and validated in this process.
pub struct PackFile {
    path: PathBuf,
    map: memmap2::Mmap,
    /// Time spent opening it.
    pub timings: OpenTimings,
}

impl fmt::Debug for PackFile {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("PackFile")
            .field("path", &self.path)
            .field("bytes", &self.map.len())
            .finish()
    }
}

impl PackFile {
    /// Maps `path`, checks the header, verifies the content hash (unless this process was told
    /// not to, see [`set_verify_hash_default`]), validates the archive and its references and
    /// checks its values' ranges.
    pub fn open(path: &Path) -> Result<PackFile, PackOpenError> {
        PackFile::open_with(path, OpenOptions::process_default())
    }

    /// [`open`](Self::open) with explicit options: the steps of the module doc in order.
    pub fn open_with(path: &Path, options: OpenOptions) -> Result<PackFile, PackOpenError> {
        let io = |cause| PackOpenError::Io {
            path: path.to_path_buf(),
            cause,
        };
        let t0 = Instant::now();
        let file = std::fs::File::open(path).map_err(io)?;
        let len = file.metadata().map_err(io)?.len();
        if len < format::HEADER_LEN as u64 {
            // Mapping an empty file fails on some systems; say what is wrong instead.
            return Err(PackOpenError::Format {
                path: path.to_path_buf(),
                cause: format::PackError::TooShort { len: len as usize },
            });
        }
        // SAFETY: the map is read-only and lives as long as `PackFile`. Mutating a mapped file
        // behind our back would be undefined behaviour; packs are never modified in place: the
        // cooker writes a temporary file and renames it over the old one, which leaves the
        // pages we mapped untouched (the old inode stays alive while mapped).
        let map = unsafe { memmap2::Mmap::map(&file) }.map_err(io)?;
        let t1 = Instant::now();
        let fmt_err = |cause| PackOpenError::Format {
            path: path.to_path_buf(),
            cause,
        };
        format::Header::read(&map).map_err(fmt_err)?;
        let th = Instant::now();
        let hash = if options.verify_hash {
            verify_hash(path, &map)?;
            Some(th.elapsed())
        } else {
            None
        };
        let t2 = Instant::now();
        let pack = format::access(&map).map_err(fmt_err)?;
        check_references(pack).map_err(|what| PackOpenError::Inconsistent {
            path: path.to_path_buf(),
            what,
        })?;
        check_ranges(pack).map_err(|what| PackOpenError::OutOfRange {
            path: path.to_path_buf(),
            what,
        })?;
        let t3 = Instant::now();
        Ok(PackFile {
            path: path.to_path_buf(),
            map,
            timings: OpenTimings {
                map: t1 - t0,
                hash,
                validate: (th - t1) + (t3 - t2),
            },
        })
    }

    /// The validated pack, borrowed from the map.
    pub fn pack(&self) -> &ArchivedPack {
        // `open` checked that the map holds at least the header.
        let archive = self.map.get(format::HEADER_LEN..).unwrap_or_default();
        // SAFETY: `open` validated these exact bytes with `format::access` (bytecheck, after the
        // header and 16-byte alignment checks) in this process, and the map is read-only and
        // never modified in place (see `open`), so they are still a valid `ArchivedPack`. This
        // is what `format::access_trusted` documents as sound; we only skip re-validation.
        unsafe { rkyv::access_unchecked::<ArchivedPack>(archive) }
    }

    /// The file this pack was mapped from.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Size of the mapped file in bytes.
    pub fn len(&self) -> usize {
        self.map.len()
    }

    /// True for an empty map (never, for a pack that opened).
    pub fn is_empty(&self) -> bool {
        self.map.is_empty()
    }

    /// The mapped bytes (header and archive).
    pub fn bytes(&self) -> &[u8] {
        &self.map
    }

    /// Releases the pages under `bytes` (a part of this map; anything else is ignored) from
    /// this process's resident memory, once they have been copied to the GPU: an
    /// `madvise(MADV_DONTNEED)` of the whole pages they touch. The file's pages stay in the
    /// page cache, and a later read of them faults them back in unchanged, so borrows of the
    /// map stay valid. A no-op where `madvise` does not exist; a failure is ignored (the pages
    /// simply stay resident).
    pub fn release(&self, bytes: &[u8]) {
        release(&self.map, bytes);
    }
}

/// Step 3 of the module doc: the archive's hash against the header's, [`UPLOAD_CHUNK`] at a
/// time, each piece's pages released once hashed.
fn verify_hash(path: &Path, map: &memmap2::Mmap) -> Result<(), PackOpenError> {
    format::verify_hash_in_pieces(map, UPLOAD_CHUNK, |piece| release(map, piece)).map_err(|cause| {
        match cause {
            format::PackError::HashMismatch => PackOpenError::HashMismatch {
                path: path.to_path_buf(),
            },
            cause => PackOpenError::Format {
                path: path.to_path_buf(),
                cause,
            },
        }
    })
}

/// [`PackFile::release`] on a map that need not be a [`PackFile`] yet.
fn release(map: &memmap2::Mmap, bytes: &[u8]) {
    #[cfg(unix)]
    {
        let base = map.as_ptr() as usize;
        let start = bytes.as_ptr() as usize;
        let Some(offset) = start.checked_sub(base) else {
            return;
        };
        let end = offset.saturating_add(bytes.len()).min(map.len());
        if offset >= end {
            return;
        }
        // The map starts on a page boundary; round outwards to whole pages.
        let page = page_size();
        let first = offset - offset % page;
        let len = (end - first).min(map.len() - first);
        // SAFETY: the range lies inside this map. The map is a read-only shared mapping of
        // a file that is never modified in place (see `open`): MADV_DONTNEED only drops
        // this process's page-table entries, and the next access of those addresses
        // reads the same bytes back from the page cache. It never zero-fills, which it
        // would only do for private anonymous or written private pages, and this map has
        // neither. So every `&[u8]` borrowed from the map keeps its contents.
        let _ =
            unsafe { map.unchecked_advise_range(memmap2::UncheckedAdvice::DontNeed, first, len) };
    }
    #[cfg(not(unix))]
    let _ = (map, bytes);
}

/// The page size the release rounds to. 4 KiB is the base page of every target shadelab is
/// built for; on a kernel with larger pages a 4 KiB-aligned start may be refused (`EINVAL`),
/// and those pages simply stay resident.
#[cfg(unix)]
fn page_size() -> usize {
    4096
}

/// A mesh's vertex streams and indices on the GPU. Streams stay separate, as in the pack.
#[derive(Debug)]
pub struct GpuMesh {
    pub positions: wgpu::Buffer,
    pub normals: wgpu::Buffer,
    pub tangents: Option<wgpu::Buffer>,
    pub uvs: Option<wgpu::Buffer>,
    pub colors: Option<wgpu::Buffer>,
    pub indices: wgpu::Buffer,
    pub index_format: wgpu::IndexFormat,
    pub index_count: u32,
    pub vertex_count: u32,
    /// Bytes uploaded for this mesh.
    pub bytes: u64,
}

/// A GPU buffer holding `bytes` (padded to a whole word), filled while mapped at creation in
/// [`UPLOAD_CHUNK`] pieces straight from the map. With `MAPPABLE_PRIMARY_BUFFERS` (requested on
/// adapters whose memory is the host's) the buffer itself is mapped and there is no staging
/// copy; otherwise wgpu stages it, as `create_buffer_init` would. Each piece's pages are
/// released after the copy when `file` is the map they came from.
pub fn buffer_from_bytes(
    device: &wgpu::Device,
    label: &str,
    bytes: &[u8],
    usage: wgpu::BufferUsages,
    file: Option<&PackFile>,
) -> wgpu::Buffer {
    let direct = device
        .features()
        .contains(wgpu::Features::MAPPABLE_PRIMARY_BUFFERS);
    let size = (bytes.len() as u64)
        .next_multiple_of(wgpu::COPY_BUFFER_ALIGNMENT)
        .max(wgpu::COPY_BUFFER_ALIGNMENT);
    let buffer = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size,
        usage: if direct {
            usage | wgpu::BufferUsages::MAP_WRITE
        } else {
            usage
        },
        mapped_at_creation: true,
    });
    // Chunk offsets are multiples of UPLOAD_CHUNK (so of wgpu::MAP_ALIGNMENT); each view is
    // rounded up to a whole word, inside the padded buffer.
    for (i, piece) in bytes.chunks(UPLOAD_CHUNK).enumerate() {
        let offset = (i * UPLOAD_CHUNK) as u64;
        let len = (piece.len() as u64).next_multiple_of(wgpu::COPY_BUFFER_ALIGNMENT);
        // Cannot fail: the range is inside the buffer, aligned, and no other view exists.
        if let Ok(mut view) = buffer.get_mapped_range_mut(offset..offset + len) {
            view.slice(..piece.len()).copy_from_slice(piece);
        }
        if let Some(f) = file {
            f.release(piece);
        }
    }
    buffer.unmap();
    buffer
}

fn buffer_from_blob(
    device: &wgpu::Device,
    label: &str,
    blob: &ArchivedBlob,
    usage: wgpu::BufferUsages,
    file: Option<&PackFile>,
) -> wgpu::Buffer {
    // `as_bytes` borrows the mapped pages.
    buffer_from_bytes(device, label, blob.as_bytes(), usage, file)
}

/// Uploads a mesh straight from the map. `None` for a mesh with nothing to draw (no vertices
/// or no indices). With `file` (the map `mesh` lies in), the pages copied are released.
pub fn upload_mesh(
    device: &wgpu::Device,
    index: usize,
    mesh: &ArchivedMesh,
    file: Option<&PackFile>,
) -> Option<GpuMesh> {
    let vertex_count = mesh.vertex_count.to_native();
    let index_count = mesh.index_count.to_native();
    if vertex_count == 0 || index_count == 0 {
        return None;
    }
    let vertex = wgpu::BufferUsages::VERTEX;
    let label = |stream: &str| format!("pack mesh {index} {stream}");
    let blob = |stream: &str, b: &ArchivedBlob, usage| {
        buffer_from_blob(device, &label(stream), b, usage, file)
    };
    // Positions and indices are also storage buffers: the barycentric wireframe (adapters
    // without POLYGON_MODE_LINE, renderer::debug) reads them by vertex pulling.
    let storage = wgpu::BufferUsages::STORAGE;
    let positions = blob("positions", &mesh.positions, vertex | storage);
    let normals = blob("normals", &mesh.normals, vertex);
    let tangents = mesh.tangents.as_ref().map(|b| blob("tangents", b, vertex));
    let uvs = mesh.uvs.as_ref().map(|b| blob("uvs", b, vertex));
    let colors = mesh.colors.as_ref().map(|b| blob("colors", b, vertex));
    let indices = blob(
        "indices",
        &mesh.indices,
        wgpu::BufferUsages::INDEX | storage,
    );
    let bytes = [
        Some(&mesh.positions),
        Some(&mesh.normals),
        mesh.tangents.as_ref(),
        mesh.uvs.as_ref(),
        mesh.colors.as_ref(),
        Some(&mesh.indices),
    ]
    .iter()
    .flatten()
    .map(|b| b.as_bytes().len() as u64)
    .sum();
    Some(GpuMesh {
        positions,
        normals,
        tangents,
        uvs,
        colors,
        indices,
        index_format: match mesh.index_format {
            ArchivedIndexFormat::U16 => wgpu::IndexFormat::Uint16,
            ArchivedIndexFormat::U32 => wgpu::IndexFormat::Uint32,
        },
        index_count,
        vertex_count,
        bytes,
    })
}

/// The wgpu format of a pack texture format.
pub fn wgpu_format(format: &ArchivedTextureFormat) -> wgpu::TextureFormat {
    match format {
        ArchivedTextureFormat::Bc7Srgb => wgpu::TextureFormat::Bc7RgbaUnormSrgb,
        ArchivedTextureFormat::Bc5Unorm => wgpu::TextureFormat::Bc5RgUnorm,
        ArchivedTextureFormat::Rgba8Srgb => wgpu::TextureFormat::Rgba8UnormSrgb,
        ArchivedTextureFormat::Rgba8Unorm => wgpu::TextureFormat::Rgba8Unorm,
    }
}

/// Why a texture was not uploaded as it is (the caller substitutes a placeholder and says so).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum TextureRefusal {
    #[error("texture {index} ({name:?}) is BC-compressed and this adapter has no TEXTURE_COMPRESSION_BC")]
    NoBc { index: usize, name: String },
    #[error("texture {index} ({name:?}) is {width}×{height}: BC textures need sides that are multiples of 4")]
    BcSize {
        index: usize,
        name: String,
        width: u32,
        height: u32,
    },
    #[error("texture {index} ({name:?}) is {width}×{height}, over this adapter's limit of {max}")]
    TooLarge {
        index: usize,
        name: String,
        width: u32,
        height: u32,
        max: u32,
    },
}

/// An uploaded texture.
#[derive(Debug)]
pub struct GpuTexture {
    pub texture: wgpu::Texture,
    pub view: wgpu::TextureView,
    pub bytes: u64,
}

/// Uploads every mip of a texture straight from the map with `queue.write_texture` (which
/// copies into wgpu's staging at once; with `file`, the mip's mapped pages are released right
/// after). Refuses BC textures when `bc_supported` is false, and sizes the adapter cannot hold.
pub fn upload_texture(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    index: usize,
    tex: &ArchivedTexture,
    bc_supported: bool,
    file: Option<&PackFile>,
) -> Result<GpuTexture, TextureRefusal> {
    let (width, height) = (tex.width.to_native(), tex.height.to_native());
    let name = tex.name.as_str().to_string();
    let compressed = matches!(
        tex.format,
        ArchivedTextureFormat::Bc7Srgb | ArchivedTextureFormat::Bc5Unorm
    );
    if compressed && !bc_supported {
        return Err(TextureRefusal::NoBc { index, name });
    }
    if compressed && (width % 4 != 0 || height % 4 != 0) {
        return Err(TextureRefusal::BcSize {
            index,
            name,
            width,
            height,
        });
    }
    let max = device.limits().max_texture_dimension_2d;
    if width > max || height > max {
        return Err(TextureRefusal::TooLarge {
            index,
            name,
            width,
            height,
            max,
        });
    }
    let format = wgpu_format(&tex.format);
    // `check_references` guaranteed 1..=⌊log2(max side)⌋+1 mips of the right extents.
    let mip_level_count = tex.mips.len() as u32;
    let texture = device.create_texture(&wgpu::TextureDescriptor {
        label: Some(&format!("pack texture {index} {name}")),
        size: wgpu::Extent3d {
            width,
            height,
            depth_or_array_layers: 1,
        },
        mip_level_count,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format,
        usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
        view_formats: &[],
    });
    let mut bytes = 0;
    for (level, mip) in tex.mips.iter().enumerate() {
        let (w, h) = (mip.width.to_native(), mip.height.to_native());
        let (bytes_per_row, rows) = if compressed {
            (w.div_ceil(4) * 16, h.div_ceil(4))
        } else {
            (w * 4, h)
        };
        let data = mip.data.as_bytes();
        let need = (bytes_per_row as usize) * (rows as usize);
        let data = &data[..need.min(data.len())];
        bytes += data.len() as u64;
        queue.write_texture(
            wgpu::TexelCopyTextureInfo {
                texture: &texture,
                mip_level: level as u32,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            data,
            wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(bytes_per_row),
                rows_per_image: Some(rows),
            },
            // Compressed mips smaller than a block are copied at their physical (block-rounded)
            // size, as WebGPU requires.
            if compressed {
                wgpu::Extent3d {
                    width: w.next_multiple_of(4),
                    height: h.next_multiple_of(4),
                    depth_or_array_layers: 1,
                }
            } else {
                wgpu::Extent3d {
                    width: w,
                    height: h,
                    depth_or_array_layers: 1,
                }
            },
        );
        if let Some(f) = file {
            f.release(data);
        }
    }
    let view = texture.create_view(&wgpu::TextureViewDescriptor::default());
    Ok(GpuTexture {
        texture,
        view,
        bytes,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing;

    fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, bytes).unwrap();
        p
    }

    #[test]
    fn opens_a_good_pack_and_borrows_blobs_from_the_map() {
        let dir = tempfile::tempdir().unwrap();
        let bytes = format::to_bytes(&testing::triangle_pack()).unwrap();
        let p = write(dir.path(), "good.pack", &bytes);
        let pf = PackFile::open(&p).unwrap();
        let pack = pf.pack();
        assert_eq!(pack.meshes.len(), 1);
        let blob = pack.meshes[0].positions.as_bytes();
        assert_eq!(blob.len(), 36);
        assert!(pf.bytes().as_ptr_range().contains(&blob.as_ptr()));
    }

    #[test]
    fn refuses_damaged_truncated_and_foreign_files_naming_them() {
        let dir = tempfile::tempdir().unwrap();
        let good = format::to_bytes(&testing::triangle_pack()).unwrap();
        let mut cases: Vec<(&str, Vec<u8>, &str)> = vec![
            ("empty.pack", vec![], "shorter than"),
            (
                "foreign.pack",
                b"PK\x03\x04 this is a zip file, not a pack, honest......".repeat(2),
                "magic",
            ),
            (
                "truncated.pack",
                good[..good.len() - 9].to_vec(),
                "truncated",
            ),
        ];
        let mut old = good.clone();
        old[8] = 7;
        cases.push(("old.pack", old, "version 7"));
        // Damage the archive's root: a garbled relative pointer must be caught by validation.
        let mut damaged = good.clone();
        let n = damaged.len();
        for b in &mut damaged[n - 16..n] {
            *b ^= 0xA5;
        }
        cases.push((
            "damaged.pack",
            damaged.clone(),
            "content hash does not match",
        ));
        for (name, bytes, needle) in cases {
            let p = write(dir.path(), name, &bytes);
            let err = PackFile::open(&p).unwrap_err().to_string();
            assert!(err.contains(name), "{name}: {err}");
            assert!(err.contains(needle), "{name}: expected {needle:?} in {err}");
        }
        // Without the hash, validation still catches the garbled root.
        let p = write(dir.path(), "damaged-unhashed.pack", &damaged);
        let skip = OpenOptions { verify_hash: false };
        let err = PackFile::open_with(&p, skip).unwrap_err().to_string();
        assert!(
            err.contains("damaged-unhashed.pack") && err.contains("invalid"),
            "{err}"
        );
        let missing = dir.path().join("missing.pack");
        let err = PackFile::open(&missing).unwrap_err().to_string();
        assert!(err.contains("missing.pack"), "{err}");
    }

    #[test]
    fn every_byte_flip_is_refused_and_without_the_hash_an_error_or_a_consistent_pack() {
        let dir = tempfile::tempdir().unwrap();
        let good = format::to_bytes(&testing::triangle_pack()).unwrap();
        let p = dir.path().join("flip.pack");
        let skip = OpenOptions { verify_hash: false };
        for i in (format::HEADER_LEN..good.len()).step_by(3) {
            let mut bad = good.clone();
            bad[i] ^= 0x5A;
            std::fs::write(&p, &bad).unwrap();
            let err = PackFile::open_with(&p, OpenOptions::default()).unwrap_err();
            assert!(err.to_string().contains("flip.pack"), "byte {i}: {err}");
            if let Ok(pf) = PackFile::open_with(&p, skip) {
                // Whatever survived validation must be internally consistent and in range.
                check_references(pf.pack()).unwrap();
                check_ranges(pf.pack()).unwrap();
                assert!(pf.timings.hash.is_none());
            }
        }
        std::fs::write(&p, &good).unwrap();
        assert!(PackFile::open_with(&p, OpenOptions::default())
            .unwrap()
            .timings
            .hash
            .is_some());
    }

    /// Resident bytes of the mapping that starts at `addr`, from `/proc/self/smaps` (`None`
    /// where it cannot be read).
    fn mapping_rss(addr: usize) -> Option<u64> {
        let smaps = std::fs::read_to_string("/proc/self/smaps").ok()?;
        let start = format!("{addr:x}-");
        let mut lines = smaps.lines().skip_while(|l| !l.starts_with(&start)).skip(1);
        let rss = lines.find(|l| l.starts_with("Rss:"))?;
        let kb: u64 = rss.split_whitespace().nth(1)?.parse().ok()?;
        Some(kb * 1024)
    }

    #[test]
    fn hashing_releases_the_pages_it_read() {
        // A pack of 32 MiB of positions: once it is open, at most one hashed piece (and the
        // few pages validation touched) of its map is resident, not the whole file.
        let mut pack = testing::triangle_pack();
        let n = (32 << 20) / 12;
        pack.meshes[0].positions = format::Blob::from_f32s(&vec![0.25; n * 3]);
        pack.meshes[0].normals = format::Blob::from_f32s(&vec![0.0; n * 3]);
        pack.meshes[0].vertex_count = n as u32;
        let dir = tempfile::tempdir().unwrap();
        let p = write(dir.path(), "big.pack", &format::to_bytes(&pack).unwrap());
        drop(pack);
        let pf = PackFile::open(&p).unwrap();
        assert!(pf.timings.hash.is_some());
        let Some(rss) = mapping_rss(pf.bytes().as_ptr() as usize) else {
            eprintln!("no /proc/self/smaps: skipped");
            return;
        };
        assert!(
            rss <= (UPLOAD_CHUNK + (1 << 20)) as u64,
            "{rss} bytes of the {}-byte map resident after hashing",
            pf.len()
        );
    }

    #[test]
    fn inconsistent_references_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let mut pack = testing::triangle_pack();
        pack.mesh_instances[0].mesh = 5;
        let p = write(
            dir.path(),
            "dangling.pack",
            &format::to_bytes(&pack).unwrap(),
        );
        let err = PackFile::open(&p).unwrap_err().to_string();
        assert!(
            err.contains("dangling.pack") && err.contains("refers to mesh 5 of 1"),
            "{err}"
        );

        let mut pack = testing::triangle_pack();
        pack.meshes[0].submeshes[0].index_count = 6;
        let p = write(dir.path(), "range.pack", &format::to_bytes(&pack).unwrap());
        let err = PackFile::open(&p).unwrap_err().to_string();
        assert!(err.contains("past the 3 indices"), "{err}");

        let mut pack = testing::triangle_pack();
        pack.textures.push(shadelab_format::Texture {
            name: "tiny".into(),
            uri: "tiny.png".into(),
            width: 1,
            height: 1,
            format: shadelab_format::TextureFormat::Rgba8Unorm,
            mips: vec![
                shadelab_format::Mip {
                    width: 1,
                    height: 1,
                    data: shadelab_format::Blob::from_bytes(&[0; 4]),
                };
                2
            ],
            placeholder: false,
        });
        let p = write(dir.path(), "mips.pack", &format::to_bytes(&pack).unwrap());
        let err = PackFile::open(&p).unwrap_err().to_string();
        assert!(err.contains("has 2 mips, at most 1 possible"), "{err}");

        let mut pack = testing::triangle_pack();
        pack.meshes[0].vertex_count = 4;
        let p = write(dir.path(), "short.pack", &format::to_bytes(&pack).unwrap());
        let err = PackFile::open(&p).unwrap_err().to_string();
        assert!(
            err.contains("positions holds 36 bytes, expected 48"),
            "{err}"
        );
    }
}
