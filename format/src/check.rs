//! The reference checks of a validated pack: what [`crate::access`]'s bytecheck cannot see.
//!
//! bytecheck proves that the archive is a well-formed object graph; [`check_references`] then
//! proves that every index a reader follows is in range and every blob is as long as its counts
//! say, section by section:
//!
//! 1. **nodes**: a parent comes before its child (so world matrices take one pass).
//! 2. **meshes**: each vertex stream holds `vertex_count` elements, the index buffer
//!    `index_count` indices, and every submesh range lies inside it.
//! 3. **materials**: every texture reference is `NONE` or a texture of the pack.
//! 4. **textures**: at least one mip, no more than `⌊log2(max side)⌋ + 1`, each of the extent
//!    its level demands and holding the bytes its format and extent demand.
//! 5. **mesh instances**: node and mesh in range, one material per submesh, each in range.
//! 6. **lights, cameras**: their node is `NONE` or in range.
//! 7. **animations**: the targeted node and op exist; `times × stride` values.
//!
//! Cost: one pass over the objects; bulk bytes are measured, not read. The *values* inside
//! index buffers are not compared with the vertex count (that would read the bulk data). The
//! error is one line that names the object by its index (and name), as the player prints it.

use crate::{
    ArchivedAnimationChannel, ArchivedBlob, ArchivedIndexFormat, ArchivedMaterial, ArchivedMesh,
    ArchivedMeshInstance, ArchivedNode, ArchivedPack, ArchivedTexture, ArchivedTextureFormat, NONE,
};

/// Bytes per element of an index format.
pub fn index_size(f: &ArchivedIndexFormat) -> u64 {
    match f {
        ArchivedIndexFormat::U16 => 2,
        ArchivedIndexFormat::U32 => 4,
    }
}

/// Bytes a mip of `width` × `height` texels takes in `format`.
pub fn mip_bytes(format: &ArchivedTextureFormat, width: u32, height: u32) -> u64 {
    let (w, h) = (width as u64, height as u64);
    match format {
        ArchivedTextureFormat::Bc7Srgb | ArchivedTextureFormat::Bc5Unorm => {
            w.div_ceil(4) * h.div_ceil(4) * 16
        }
        ArchivedTextureFormat::Rgba8Srgb | ArchivedTextureFormat::Rgba8Unorm => w * h * 4,
    }
}

fn blob_at_least(blob: &ArchivedBlob, bytes: u64, what: &dyn Fn() -> String) -> Result<(), String> {
    let have = blob.as_bytes().len() as u64;
    if have < bytes {
        return Err(format!("{} holds {have} bytes, expected {bytes}", what()));
    }
    Ok(())
}

fn index_ok(i: u32, len: usize) -> bool {
    (i as usize) < len
}

/// Checks every cross reference and blob size of a validated pack, in the order of the module
/// doc; the first failure is the error.
pub fn check_references(pack: &ArchivedPack) -> Result<(), String> {
    let n_nodes = pack.nodes.len();
    check_nodes(pack.nodes.as_slice())?;
    for (i, mesh) in pack.meshes.iter().enumerate() {
        check_mesh(i, mesh)?;
    }
    for (i, m) in pack.materials.iter().enumerate() {
        check_material(i, m, pack.textures.len())?;
    }
    for (i, t) in pack.textures.iter().enumerate() {
        check_texture(i, t)?;
    }
    for (i, inst) in pack.mesh_instances.iter().enumerate() {
        check_mesh_instance(i, inst, pack)?;
    }
    for (i, l) in pack.lights.iter().enumerate() {
        let node = l.node.to_native();
        if node != NONE && !index_ok(node, n_nodes) {
            return Err(format!("light {i} refers to node {node} of {n_nodes}"));
        }
    }
    for (i, c) in pack.cameras.iter().enumerate() {
        let node = c.node.to_native();
        if node != NONE && !index_ok(node, n_nodes) {
            return Err(format!("camera {i} refers to node {node} of {n_nodes}"));
        }
    }
    for (i, a) in pack.animations.iter().enumerate() {
        check_animation(i, a, pack.nodes.as_slice())?;
    }
    Ok(())
}

/// Step 1 of the module doc: parents before children.
fn check_nodes(nodes: &[ArchivedNode]) -> Result<(), String> {
    for (i, node) in nodes.iter().enumerate() {
        let p = node.parent.to_native();
        if p != NONE && p as usize >= i {
            return Err(format!(
                "node {i} ({:?}) has parent {p}, which does not come before it",
                node.name.as_str()
            ));
        }
    }
    Ok(())
}

/// Step 2 of the module doc: stream and index buffer sizes, submesh ranges.
fn check_mesh(i: usize, mesh: &ArchivedMesh) -> Result<(), String> {
    let name = mesh.name.as_str();
    let v = mesh.vertex_count.to_native() as u64;
    blob_at_least(&mesh.positions, v * 12, &|| {
        format!("mesh {i} ({name:?}) positions")
    })?;
    blob_at_least(&mesh.normals, v * 12, &|| {
        format!("mesh {i} ({name:?}) normals")
    })?;
    if let Some(t) = mesh.tangents.as_ref() {
        blob_at_least(t, v * 16, &|| format!("mesh {i} ({name:?}) tangents"))?;
    }
    if let Some(uv) = mesh.uvs.as_ref() {
        blob_at_least(uv, v * 8, &|| format!("mesh {i} ({name:?}) uvs"))?;
    }
    if let Some(c) = mesh.colors.as_ref() {
        blob_at_least(c, v * 16, &|| format!("mesh {i} ({name:?}) colors"))?;
    }
    let count = mesh.index_count.to_native() as u64;
    blob_at_least(
        &mesh.indices,
        count * index_size(&mesh.index_format),
        &|| format!("mesh {i} ({name:?}) indices"),
    )?;
    for (s, sub) in mesh.submeshes.iter().enumerate() {
        let end = sub.first_index.to_native() as u64 + sub.index_count.to_native() as u64;
        if end > count {
            return Err(format!(
                "mesh {i} ({name:?}) submesh {s} ends at index {end}, past the {count} indices"
            ));
        }
    }
    Ok(())
}

/// Step 3 of the module doc: texture references of a material.
fn check_material(i: usize, m: &ArchivedMaterial, n_textures: usize) -> Result<(), String> {
    let tex_ref = |t: u32, what: &dyn Fn() -> String| -> Result<(), String> {
        if t != NONE && !index_ok(t, n_textures) {
            return Err(format!("{} refers to texture {t} of {n_textures}", what()));
        }
        Ok(())
    };
    let name = m.name.as_str();
    let what = |slot: &str| format!("material {i} ({name:?}) {slot}");
    tex_ref(m.diffuse.texture.to_native(), &|| what("diffuse"))?;
    tex_ref(m.specular.texture.to_native(), &|| what("specular"))?;
    tex_ref(m.emission.texture.to_native(), &|| what("emission"))?;
    tex_ref(m.normal_map.to_native(), &|| what("normal map"))?;
    Ok(())
}

/// Step 4 of the module doc: mip count, extents and sizes of a texture.
fn check_texture(i: usize, t: &ArchivedTexture) -> Result<(), String> {
    let name = t.name.as_str();
    if t.mips.is_empty() {
        return Err(format!("texture {i} ({name:?}) has no mips"));
    }
    let (w, h) = (t.width.to_native(), t.height.to_native());
    if w == 0 || h == 0 {
        return Err(format!("texture {i} ({name:?}) is {w}×{h}"));
    }
    let max_mips = 32 - w.max(h).leading_zeros() as usize; // ⌊log2(max(w, h))⌋ + 1
    if t.mips.len() > max_mips {
        return Err(format!(
            "texture {i} ({name:?}) of {w}×{h} has {} mips, at most {max_mips} possible",
            t.mips.len()
        ));
    }
    for (level, mip) in t.mips.iter().enumerate() {
        let (ew, eh) = ((w >> level).max(1), (h >> level).max(1));
        let (mw, mh) = (mip.width.to_native(), mip.height.to_native());
        if (mw, mh) != (ew, eh) {
            return Err(format!(
                "texture {i} ({name:?}) mip {level} is {mw}×{mh}, expected {ew}×{eh}"
            ));
        }
        blob_at_least(&mip.data, mip_bytes(&t.format, mw, mh), &|| {
            format!("texture {i} ({name:?}) mip {level}")
        })?;
    }
    Ok(())
}

/// Step 5 of the module doc: node, mesh and materials of a mesh instance.
fn check_mesh_instance(
    i: usize,
    inst: &ArchivedMeshInstance,
    pack: &ArchivedPack,
) -> Result<(), String> {
    let (n_nodes, n_meshes, n_materials) =
        (pack.nodes.len(), pack.meshes.len(), pack.materials.len());
    let (node, mesh) = (inst.node.to_native(), inst.mesh.to_native());
    if !index_ok(node, n_nodes) {
        return Err(format!(
            "mesh instance {i} refers to node {node} of {n_nodes}"
        ));
    }
    let Some(m) = pack.meshes.get(mesh as usize) else {
        return Err(format!(
            "mesh instance {i} refers to mesh {mesh} of {n_meshes}"
        ));
    };
    if inst.materials.len() != m.submeshes.len() {
        return Err(format!(
            "mesh instance {i} binds {} to {}",
            crate::count(inst.materials.len() as u64, "material", "materials"),
            crate::count(m.submeshes.len() as u64, "submesh", "submeshes")
        ));
    }
    for mat in inst.materials.iter() {
        let mat = mat.to_native();
        if !index_ok(mat, n_materials) {
            return Err(format!(
                "mesh instance {i} refers to material {mat} of {n_materials}"
            ));
        }
    }
    Ok(())
}

/// Step 7 of the module doc: target and key layout of an animation channel.
fn check_animation(
    i: usize,
    a: &ArchivedAnimationChannel,
    nodes: &[ArchivedNode],
) -> Result<(), String> {
    let n_nodes = nodes.len();
    let node = a.node.to_native();
    let Some(n) = nodes.get(node as usize) else {
        return Err(format!(
            "animation channel {i} targets node {node} of {n_nodes}"
        ));
    };
    let op = a.op.to_native();
    if !index_ok(op, n.ops.len()) {
        return Err(format!(
            "animation channel {i} targets op {op} of node {node}, which has {}",
            n.ops.len()
        ));
    }
    let stride = a.stride.to_native() as u64;
    if stride == 0 || a.times.len() as u64 * stride != a.values.len() as u64 {
        return Err(format!(
            "animation channel {i} has {} keys of stride {stride} but {} values",
            a.times.len(),
            a.values.len()
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mip_sizes() {
        assert_eq!(mip_bytes(&ArchivedTextureFormat::Bc7Srgb, 1, 1), 16);
        assert_eq!(mip_bytes(&ArchivedTextureFormat::Bc5Unorm, 8, 6), 64);
        assert_eq!(mip_bytes(&ArchivedTextureFormat::Rgba8Unorm, 3, 2), 24);
    }
}
