//! The parse floor (issue 14): what any cook of a COLLADA file must at least do, on one thread.
//! It reads the file, decodes it and builds roxmltree's DOM as the cooker does, and parses every
//! number list with the cooker's own parsers, then stops: no lowering, no consolidation, no pack.

use shadelab_cooker::collada::{floats, text};
use std::path::Path;

/// The element names whose text is a number list, and how each is parsed.
enum List {
    Floats,
    Ints,
    Indices,
}

fn list(name: &str) -> Option<List> {
    match name {
        "float_array" => Some(List::Floats),
        "int_array" => Some(List::Ints),
        "p" | "vcount" | "h" => Some(List::Indices),
        _ => None,
    }
}

/// Runs the floor on `dae` on one thread; how many numbers it parsed.
pub fn run(dae: &Path) -> Result<usize, Box<dyn std::error::Error + Send + Sync>> {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
    pool.install(|| {
        let bytes = std::fs::read(dae)?;
        let text = text::decode(dae, &bytes)?;
        let opts = roxmltree::ParsingOptions {
            allow_dtd: true,
            nodes_limit: u32::MAX,
            ..Default::default()
        };
        let doc = roxmltree::Document::parse_with_options(&text, opts)?;
        let mut values = 0usize;
        for n in doc.descendants().filter(|n| n.is_element()) {
            let Some(kind) = list(n.tag_name().name()) else {
                continue;
            };
            for t in n.children().filter(|c| c.is_text()) {
                let t = t.text().unwrap_or("");
                values += match kind {
                    List::Floats => floats::parse_f32s(t)?.values.len(),
                    List::Ints => floats::parse_i32s(t)?.len(),
                    List::Indices => floats::parse_u32s(t)?.len(),
                };
            }
        }
        Ok(values)
    })
}
