//! Bytes → a 16-byte aligned buffer → `shadelab_format::access` → `shadelab_format::check_references`
//! → `shadelab_format::check_ranges`.
//! Must never panic. When the archive validates, the reference checks run, and every mesh and
//! texture blob and every index is walked, as a player that trusted `access` alone would:
//! reading them must not panic either. When the checks pass, every submesh range must lie
//! inside its mesh's index buffer.
#![no_main]

use libfuzzer_sys::fuzz_target;
use shadelab_format::{
    access, check_ranges, check_references, ArchivedIndexFormat, Header, HEADER_LEN,
};

fuzz_target!(|data: &[u8]| {
    let mut buf = vec![0u8; data.len() + 16];
    let start = buf.as_ptr().align_offset(16);
    buf[start..start + data.len()].copy_from_slice(data);
    let bytes = &buf[start..start + data.len()];
    let _ = Header::read(bytes);
    let Ok(pack) = access(bytes) else {
        return;
    };
    assert!(bytes.len() >= HEADER_LEN);
    let checked = check_references(pack).is_ok();
    if checked {
        // The range checks run on what the player opens: they must not panic either.
        let _ = check_ranges(pack);
    }
    let mut out_of_range = 0u64;
    for m in pack.meshes.iter() {
        let v = u64::from(m.vertex_count.to_native());
        for blob in [&m.positions, &m.normals, &m.indices]
            .into_iter()
            .chain(m.tangents.as_ref())
            .chain(m.uvs.as_ref())
        {
            let b = blob.as_bytes();
            assert!(b.len() <= blob.words.len() * 4);
            std::hint::black_box(b.iter().fold(0u8, |a, &x| a ^ x));
        }
        let ib = m.indices.as_bytes();
        let (size, count) = match m.index_format {
            ArchivedIndexFormat::U16 => (2, m.index_count.to_native() as usize),
            ArchivedIndexFormat::U32 => (4, m.index_count.to_native() as usize),
        };
        for c in ib.chunks_exact(size).take(count) {
            let i = match size {
                2 => u64::from(u16::from_le_bytes([c[0], c[1]])),
                _ => u64::from(u32::from_le_bytes([c[0], c[1], c[2], c[3]])),
            };
            out_of_range += u64::from(i >= v);
        }
        for s in m.submeshes.iter() {
            let (first, n) = (s.first_index.to_native(), s.index_count.to_native());
            if checked {
                assert!(u64::from(first) + u64::from(n) <= ib.len() as u64 / size as u64);
            }
            std::hint::black_box((first, s.material_symbol.as_str()));
        }
    }
    for t in pack.textures.iter() {
        for mip in t.mips.iter() {
            let b = mip.data.as_bytes();
            std::hint::black_box(b.iter().fold(0u8, |a, &x| a ^ x));
        }
    }
    for n in pack.nodes.iter() {
        std::hint::black_box((n.name.as_str(), n.parent.to_native(), n.ops.len()));
    }
    std::hint::black_box(out_of_range);
});
