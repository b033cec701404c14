//! Bytes → the whole cook in memory (text decoding, XML, lowering, consolidation, textures,
//! encoding), as `cooker build` runs it on one file. Must never panic, hang or allocate without
//! bound: every input gives a pack that validates, or an error that names the file.
#![no_main]

use shadelab_cooker::build::cook_bytes;
use shadelab_cooker::settings::Settings;
use shadelab_cooker::timings::Timings;
use libfuzzer_sys::fuzz_target;
use std::path::Path;

/// Where the input "lies": a folder that does not exist, so image URIs resolve to missing files
/// (placeholders) unless the input names an absolute path.
const NAME: &str = "fuzz-input/scene.dae";

fuzz_target!(|data: &[u8]| {
    let path = Path::new(NAME);
    match cook_bytes(
        path,
        data.to_vec(),
        [0; 32],
        &Settings::default(),
        &Timings::new(),
    ) {
        Ok((pack, _warnings)) => {
            // The pack the cooker wrote must open (access needs 16-byte alignment).
            let mut buf = vec![0u8; pack.len() + 16];
            let start = buf.as_ptr().align_offset(16);
            buf[start..start + pack.len()].copy_from_slice(&pack);
            let bytes = &buf[start..start + pack.len()];
            shadelab_format::verify_hash(bytes).expect("the cooker's own hash");
            let archived = shadelab_format::access(bytes).expect("the cooker's own pack");
            for m in archived.meshes.iter() {
                let v = m.vertex_count.to_native();
                assert!(m.positions.as_bytes().len() >= v as usize * 12);
                assert!(m.normals.as_bytes().len() >= v as usize * 12);
            }
        }
        Err(e) => {
            let message = e.to_string();
            assert!(message.contains(NAME), "error without the file: {message}");
        }
    }
});
