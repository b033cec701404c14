//! How well the triangle order of cooked packs reuses the GPU's post-transform vertex cache:
//! meshoptimizer's `analyzeVertexCache` on every mesh of every pack in each folder given, as
//! transformed vertices per triangle (ATVR, lower is better: 0.5 is the limit for a regular
//! grid, 3 for no reuse at all), under the three models its documentation gives: a 16-entry
//! FIFO, AMD (14 entries, warps of 64, primitive groups of 128) and NVIDIA (32, 32, 32).
//! Weighted by triangles over meshes of at least 100 triangles. docs/BENCHMARKS.md, "The vertex
//! cache optimiser", compares `cooker build --vertex-cache fifo` with `table` this way:
//!
//! ```text
//! cargo run --release -p shadelab-cooker --example vertex_cache -- FOLDER...
//! ```

use std::path::{Path, PathBuf};

use shadelab_format::{self as format, ArchivedIndexFormat};

/// (name, cache size, warp size, primitive group size) as `meshopt_analyzeVertexCache` takes.
const MODELS: [(&str, u32, u32, u32); 3] = [
    ("FIFO 16", 16, 0, 0),
    ("AMD", 14, 64, 128),
    ("NVIDIA", 32, 32, 32),
];

/// Meshes below this many triangles say little about an order and are left out.
const MIN_TRIANGLES: usize = 100;

fn main() -> Result<(), String> {
    let folders: Vec<PathBuf> = std::env::args_os().skip(1).map(PathBuf::from).collect();
    if folders.is_empty() {
        return Err("usage: vertex_cache FOLDER...".into());
    }
    let models: Vec<String> = MODELS.iter().map(|m| format!("ATVR {}", m.0)).collect();
    println!("| packs | meshes | triangles | {} |", models.join(" | "));
    println!("|---|---:|---:|---:|---:|---:|");
    for folder in &folders {
        let (meshes, triangles, sums) = analyse(folder)?;
        let atvr = |k: usize| sums[k] / triangles.max(1) as f64;
        println!(
            "| `{}` | {meshes} | {triangles} | {:.4} | {:.4} | {:.4} |",
            folder.display(),
            atvr(0),
            atvr(1),
            atvr(2)
        );
    }
    Ok(())
}

/// Meshes, triangles and per model the triangle-weighted sum of ATVR over the folder's packs.
fn analyse(folder: &Path) -> Result<(usize, usize, [f64; 3]), String> {
    let mut packs: Vec<PathBuf> = std::fs::read_dir(folder)
        .map_err(|e| format!("{}: {e}", folder.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "pack"))
        .collect();
    packs.sort();
    let (mut meshes, mut triangles, mut sums) = (0, 0, [0.0; 3]);
    for path in packs {
        let bytes = format::read_aligned(&path).map_err(|e| format!("{}: {e}", path.display()))?;
        let pack = format::access(&bytes).map_err(|e| format!("{}: {e}", path.display()))?;
        for mesh in pack.meshes.iter() {
            let bytes = mesh.indices.as_bytes();
            let indices: Vec<u32> = match mesh.index_format {
                ArchivedIndexFormat::U16 => bytes
                    .chunks_exact(2)
                    .map(|c| u32::from(u16::from_le_bytes([c[0], c[1]])))
                    .collect(),
                ArchivedIndexFormat::U32 => bytes
                    .chunks_exact(4)
                    .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                    .collect(),
            };
            let n = indices.len() / 3;
            if n < MIN_TRIANGLES {
                continue;
            }
            let vertices = mesh.vertex_count.to_native() as usize;
            for (k, &(_, cache, warp, group)) in MODELS.iter().enumerate() {
                let stats = meshopt::analyze_vertex_cache(&indices, vertices, cache, warp, group);
                sums[k] += f64::from(stats.atvr) * n as f64;
            }
            meshes += 1;
            triangles += n;
        }
    }
    Ok((meshes, triangles, sums))
}
