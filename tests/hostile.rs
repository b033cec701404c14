//! Hostile input (issue 2, "Bad input"): a stable, deterministic stand-in for the fuzz targets
//! of `fuzz/` (which need nightly), plus named hard cases.
//!
//! - **COLLADA mutation smoke** ([`collada_mutation_smoke`]): a xorshift generator with fixed
//!   seeds mutates small documents written here and a few small files of `../shared/corpus`
//!   (read where they are): bit flips, byte insertions and deletions, chunk duplication,
//!   numbers and attribute values replaced by huge, negative or NaN ones, truncation. Every
//!   mutation is cooked in memory through the library ([`shadelab_cooker::build::cook_bytes`]) on its own
//!   thread, under `catch_unwind`, watched for [`WATCHDOG`]. It must give a pack that opens and
//!   holds only in-range references, in-range index values and finite vertex data, or an error
//!   that names the file.
//! - **Pack mutation smoke** ([`pack_mutation_smoke`]): the bytes of valid cooked packs are
//!   damaged; [`shadelab_format::access`] must refuse them, or the runtime's
//!   [`shadelab_format::check_references`] must, or what is left must be in range when walked
//!   (index *values* are counted and reported, not required: the runtime documents that it
//!   leaves them to the GPU's robust buffer access), and the runtime's CPU scene must build
//!   from it without panicking.
//! - **Named cases**: counts of `u32::MAX`, `stride="0"`, ten million indices from a small file,
//!   100 000 nested nodes, a polygon of a million corners, NaN in every number, and more.
//!
//! A failing input is written to `target/test-output/hostile/` with the seed and mutation
//! index that produced it, so it can be replayed. Run with
//! `cargo test --release --test hostile -- --nocapture` to see the tallies.

use shadelab_cooker::build::cook_bytes;
use shadelab_cooker::settings::Settings;
use shadelab_cooker::timings::Timings;
use shadelab_format::{self as format, ArchivedIndexFormat, ArchivedPack, NONE};
use shadelab_testkit::collada::{Asset, Document, FloatStyle};
use std::collections::BTreeMap;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::Duration;

/// A cook that takes longer than this is a hang (the corpus test's bound).
const WATCHDOG: Duration = Duration::from_secs(10);

/// xorshift64* (Vigna): small, fast, and the same sequence on every platform.
struct Rng(u64);

impl Rng {
    fn new(seed: u64) -> Rng {
        Rng(seed.max(1))
    }

    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }

    /// Uniform in `0..n` (`n > 0`).
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }

    fn pick<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        &items[self.below(items.len())]
    }
}

// ---------------------------------------------------------------------------------------------
// Seed documents
//
// The seeds stay raw text, not the test kit's writer: the mutation passes pick byte positions
// with a fixed-seed RNG, so a seed's exact bytes are what is tested, and the named hard cases
// below edit TRIANGLE's exact text with `replace`. They hold on purpose what a writer would not
// write (no namespace, a 1.5 document, empty ids, accessors without stride, `<ph>`, skins).

/// Every feature the cooker reads, small: a textured, normal-mapped phong box (polylist) with
/// bind_vertex_input, polygons with a hole, a concave polygon, strips, fans, lines, a skin
/// controller, a library node instanced twice, each transform kind, four light kinds, two
/// cameras, animations (linear, step, bezier), Z_UP in centimetres.
const SCENE: &str = r##"<?xml version="1.0" encoding="utf-8"?>
<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">
<asset><unit meter="0.01" name="centimeter"/><up_axis>Z_UP</up_axis></asset>
<library_images>
<image id="img"><init_from>tex/brick%20wall.png</init_from></image>
<image id="nrm"><init_from>file:///nonexistent/normal.tga</init_from></image>
</library_images>
<library_effects>
<effect id="fx"><profile_COMMON>
<newparam sid="surf"><surface type="2D"><init_from>img</init_from></surface></newparam>
<newparam sid="samp"><sampler2D><source>surf</source></sampler2D></newparam>
<technique sid="t"><phong>
<emission><color>0 0 0 1</color></emission>
<diffuse><texture texture="samp" texcoord="UV0"/></diffuse>
<specular><color>0.5 0.5 0.5 1</color></specular>
<shininess><float>32</float></shininess>
<transparent opaque="A_ONE"><color>1 1 1 1</color></transparent>
<transparency><float>1</float></transparency>
</phong></technique>
<extra><technique profile="FCOLLADA"><bump><texture texture="nrm" texcoord="UV0"/></bump></technique></extra>
</profile_COMMON>
<extra><technique profile="MAX3D"><double_sided>1</double_sided></technique></extra>
</effect>
<effect id="fx2"><profile_COMMON><newparam sid="c"><float4>0.8 0.2 0.2 1</float4></newparam>
<technique sid="t"><blinn><diffuse><param ref="c"/></diffuse><specular><color>1 1 1 1</color></specular><shininess><float>8</float></shininess></blinn></technique></profile_COMMON></effect>
</library_effects>
<library_materials>
<material id="mat"><instance_effect url="#fx"/></material>
<material id="red"><instance_effect url="#fx2"/></material>
</library_materials>
<library_geometries>
<geometry id="box"><mesh>
<source id="box-pos"><float_array id="box-pos-a" count="24">-1 -1 -1 1 -1 -1 1 1 -1 -1 1 -1 -1 -1 1 1 -1 1 1 1 1 -1 1 1</float_array>
<technique_common><accessor source="#box-pos-a" count="8" stride="3"><param name="X" type="float"/><param name="Y" type="float"/><param name="Z" type="float"/></accessor></technique_common></source>
<source id="box-n"><float_array id="box-n-a" count="18">0 0 -1 0 0 1 0 -1 0 0 1 0 -1 0 0 1 0 0</float_array>
<technique_common><accessor source="#box-n-a" count="6" stride="3"><param name="X" type="float"/><param name="Y" type="float"/><param name="Z" type="float"/></accessor></technique_common></source>
<source id="box-uv"><float_array id="box-uv-a" count="8">0 0 1 0 1 1 0 1</float_array>
<technique_common><accessor source="#box-uv-a" count="4" stride="2"><param name="S" type="float"/><param name="T" type="float"/></accessor></technique_common></source>
<vertices id="box-v"><input semantic="POSITION" source="#box-pos"/></vertices>
<polylist material="m" count="6">
<input semantic="VERTEX" source="#box-v" offset="0"/>
<input semantic="NORMAL" source="#box-n" offset="1"/>
<input semantic="TEXCOORD" source="#box-uv" offset="2" set="0"/>
<vcount>4 4 4 4 4 4</vcount>
<p>0 0 0 3 0 1 2 0 2 1 0 3  4 1 0 5 1 1 6 1 2 7 1 3  0 2 0 1 2 1 5 2 2 4 2 3  2 3 0 3 3 1 7 3 2 6 3 3  0 4 0 4 4 1 7 4 2 3 4 3  1 5 0 2 5 1 6 5 2 5 5 3</p>
</polylist>
</mesh></geometry>
<geometry id="shapes"><mesh>
<source id="sh-pos"><float_array id="sh-pos-a" count="54">0 0 0 4 0 0 4 4 0 0 4 0 1 1 0 1 3 0 3 3 0 3 1 0 5 0 0 7 0 0 7 1 0 6 1 0 6 3 0 5 3 0 0 5 0 1 5 0 0 6 0 1 6 0</float_array>
<technique_common><accessor source="#sh-pos-a" count="18" stride="3"><param name="X" type="float"/><param name="Y" type="float"/><param name="Z" type="float"/></accessor></technique_common></source>
<vertices id="sh-v"><input semantic="POSITION" source="#sh-pos"/></vertices>
<polygons material="red" count="2"><input semantic="VERTEX" source="#sh-v" offset="0"/>
<ph><p>0 1 2 3</p><h>4 5 6 7</h></ph><p>8 9 10 11 12 13</p></polygons>
<tristrips material="red" count="1"><input semantic="VERTEX" source="#sh-v" offset="0"/><p>14 15 16 17</p></tristrips>
<trifans count="1"><input semantic="VERTEX" source="#sh-v" offset="0"/><p>8 9 10 11</p></trifans>
<triangles count="1"><input semantic="VERTEX" source="#sh-v" offset="0"/><p>0 1 2</p></triangles>
<lines count="1"><input semantic="VERTEX" source="#sh-v" offset="0"/><p>0 1</p></lines>
</mesh></geometry>
</library_geometries>
<library_controllers><controller id="skin"><skin source="#box">
<bind_shape_matrix>1 0 0 0 0 1 0 0 0 0 1 2 0 0 0 1</bind_shape_matrix>
</skin></controller></library_controllers>
<library_lights>
<light id="amb"><technique_common><ambient><color>0.1 0.1 0.1</color></ambient></technique_common></light>
<light id="sun"><technique_common><directional><color>1 1 0.9</color></directional></technique_common></light>
<light id="lamp"><technique_common><point><color>1 0.5 0.2</color><constant_attenuation>1</constant_attenuation><linear_attenuation>0.01</linear_attenuation><quadratic_attenuation>0.001</quadratic_attenuation></point></technique_common></light>
<light id="spot"><technique_common><spot><color>2 2 2</color><constant_attenuation>1</constant_attenuation><quadratic_attenuation>0.01</quadratic_attenuation><falloff_angle>40</falloff_angle><falloff_exponent>2</falloff_exponent></spot></technique_common></light>
</library_lights>
<library_cameras>
<camera id="persp"><optics><technique_common><perspective><xfov>60</xfov><aspect_ratio>1.5</aspect_ratio><znear>1</znear><zfar>1000</zfar></perspective></technique_common></optics></camera>
<camera id="ortho"><optics><technique_common><orthographic><xmag>10</xmag><ymag>5</ymag><znear>0.1</znear><zfar>100</zfar></orthographic></technique_common></optics></camera>
</library_cameras>
<library_nodes><node id="wheel"><rotate sid="spin">0 0 1 0</rotate>
<instance_geometry url="#shapes"><bind_material><technique_common><instance_material symbol="red" target="#red"/></technique_common></bind_material></instance_geometry>
</node></library_nodes>
<library_visual_scenes><visual_scene id="vs">
<node id="root"><translate sid="t">0 0 1</translate><rotate sid="rz">0 0 1 45</rotate><scale sid="s">1 1 1</scale>
<instance_geometry url="#box"><bind_material><technique_common>
<instance_material symbol="m" target="#mat"><bind_vertex_input semantic="UV0" input_semantic="TEXCOORD" input_set="0"/></instance_material>
</technique_common></bind_material></instance_geometry>
<node id="child"><matrix sid="mtx">1 0 0 3 0 1 0 0 0 0 1 0 0 0 0 1</matrix>
<instance_node url="#wheel"/><instance_node url="#wheel"/>
<instance_controller url="#skin"><bind_material><technique_common><instance_material symbol="m" target="#red"/></technique_common></bind_material></instance_controller>
</node>
</node>
<node id="lights"><lookat>5 5 5 0 0 0 0 0 1</lookat><instance_light url="#sun"/><instance_light url="#lamp"/><instance_light url="#spot"/><instance_light url="#amb"/></node>
<node id="cam"><translate>0 -10 2</translate><skew>10 1 0 0 0 1 0</skew><instance_camera url="#persp"/><instance_camera url="#ortho"/></node>
</visual_scene></library_visual_scenes>
<library_animations>
<animation id="a1"><animation id="a1-inner">
<source id="a1-in"><float_array id="a1-in-a" count="3">0 1 2</float_array><technique_common><accessor source="#a1-in-a" count="3"><param name="TIME" type="float"/></accessor></technique_common></source>
<source id="a1-out"><float_array id="a1-out-a" count="3">0 2.5 -1</float_array><technique_common><accessor source="#a1-out-a" count="3"><param name="X" type="float"/></accessor></technique_common></source>
<source id="a1-i"><Name_array id="a1-i-a" count="3">LINEAR STEP LINEAR</Name_array><technique_common><accessor source="#a1-i-a" count="3"><param name="INTERPOLATION" type="Name"/></accessor></technique_common></source>
<sampler id="a1-s"><input semantic="INPUT" source="#a1-in"/><input semantic="OUTPUT" source="#a1-out"/><input semantic="INTERPOLATION" source="#a1-i"/></sampler>
<channel source="#a1-s" target="root/t.X"/>
</animation></animation>
<animation id="a2">
<source id="a2-in"><float_array id="a2-in-a" count="2">0 1</float_array><technique_common><accessor source="#a2-in-a" count="2"><param name="TIME" type="float"/></accessor></technique_common></source>
<source id="a2-out"><float_array id="a2-out-a" count="2">0 360</float_array><technique_common><accessor source="#a2-out-a" count="2"><param name="ANGLE" type="float"/></accessor></technique_common></source>
<source id="a2-ti"><float_array id="a2-ti-a" count="4">-0.3 0 0.7 360</float_array><technique_common><accessor source="#a2-ti-a" count="2" stride="2"><param name="X" type="float"/><param name="Y" type="float"/></accessor></technique_common></source>
<source id="a2-to"><float_array id="a2-to-a" count="4">0.3 0 1.3 360</float_array><technique_common><accessor source="#a2-to-a" count="2" stride="2"><param name="X" type="float"/><param name="Y" type="float"/></accessor></technique_common></source>
<source id="a2-i"><Name_array id="a2-i-a" count="2">BEZIER BEZIER</Name_array><technique_common><accessor source="#a2-i-a" count="2"><param name="INTERPOLATION" type="Name"/></accessor></technique_common></source>
<sampler id="a2-s"><input semantic="INPUT" source="#a2-in"/><input semantic="OUTPUT" source="#a2-out"/><input semantic="IN_TANGENT" source="#a2-ti"/><input semantic="OUT_TANGENT" source="#a2-to"/><input semantic="INTERPOLATION" source="#a2-i"/></sampler>
<channel source="#a2-s" target="wheel/spin.ANGLE"/>
</animation>
<animation id="a3">
<source id="a3-in"><float_array id="a3-in-a" count="2">0 1</float_array><technique_common><accessor source="#a3-in-a" count="2"><param name="TIME" type="float"/></accessor></technique_common></source>
<source id="a3-out"><float_array id="a3-out-a" count="32">1 0 0 3 0 1 0 0 0 0 1 0 0 0 0 1 1 0 0 3 0 1 0 1 0 0 1 0 0 0 0 1</float_array><technique_common><accessor source="#a3-out-a" count="2" stride="16"><param name="TRANSFORM" type="float4x4"/></accessor></technique_common></source>
<sampler id="a3-s"><input semantic="INPUT" source="#a3-in"/><input semantic="OUTPUT" source="#a3-out"/></sampler>
<channel source="#a3-s" target="child/mtx"/>
</animation>
</library_animations>
<scene><instance_visual_scene url="#vs"/></scene>
</COLLADA>
"##;

/// A Y_UP triangles mesh with several inputs sharing offsets, two TEXCOORD sets, integer
/// arrays and an accessor with stride, offset and an unnamed param; 1.5-style image reference.
const SHARED: &str = r##"<?xml version="1.0"?>
<COLLADA xmlns="http://www.collada.org/2008/03/COLLADASchema" version="1.5.0">
<asset><up_axis>X_UP</up_axis></asset>
<library_images><image id="i"><init_from><ref>C:\textures\wood.jpg</ref></init_from></image></library_images>
<library_effects><effect id="e"><profile_COMMON><newparam sid="s"><sampler2D><instance_image url="#i"/></sampler2D></newparam>
<technique sid="t"><lambert><diffuse><texture texture="s" texcoord="CH1"/></diffuse></lambert></technique></profile_COMMON></effect></library_effects>
<library_materials><material id="m"><instance_effect url="#e"/></material></library_materials>
<library_geometries><geometry id="g"><mesh>
<source id="p"><float_array id="pa" count="17">9 9 0 0 0 7 1 0 0 7 1 1 0 7 0 1 0</float_array>
<technique_common><accessor source="#pa" count="4" stride="4" offset="1"><param name="X" type="float"/><param name="Y" type="float"/><param type="float"/><param name="Z" type="float"/></accessor></technique_common></source>
<source id="n"><int_array id="na" count="3">0 0 1</int_array>
<technique_common><accessor source="#na" count="1" stride="3"><param name="X" type="int"/><param name="Y" type="int"/><param name="Z" type="int"/></accessor></technique_common></source>
<source id="u0"><float_array id="u0a" count="8">0 0 1 0 1 1 0 1</float_array><technique_common><accessor source="#u0a" count="4" stride="2"><param name="S" type="float"/><param name="T" type="float"/></accessor></technique_common></source>
<source id="u1"><float_array id="u1a" count="8">0.5 0.5 0.25 0.5 0.25 0.25 0.5 0.25</float_array><technique_common><accessor source="#u1a" count="4" stride="2"><param name="S" type="float"/><param name="T" type="float"/></accessor></technique_common></source>
<vertices id="v"><input semantic="POSITION" source="#p"/><input semantic="TEXCOORD" source="#u0"/></vertices>
<triangles material="sym" count="2">
<input semantic="VERTEX" source="#v" offset="0"/><input semantic="NORMAL" source="#n" offset="1"/>
<input semantic="TEXCOORD" source="#u0" offset="0" set="0"/><input semantic="TEXCOORD" source="#u1" offset="2" set="1"/>
<p>0 0 0 1 0 1 2 0 2 0 0 0 2 0 2 3 0 3</p></triangles>
</mesh></geometry></library_geometries>
<library_visual_scenes><visual_scene id=""><node><instance_geometry url="#g"><bind_material><technique_common>
<instance_material symbol="sym" target="#m"><bind_vertex_input semantic="CH1" input_semantic="TEXCOORD" input_set="1"/></instance_material>
</technique_common></bind_material></instance_geometry></node></visual_scene></library_visual_scenes>
<scene><instance_visual_scene url="#"/></scene>
</COLLADA>
"##;

/// The smallest scene: one triangle.
const TRIANGLE: &str = r##"<?xml version="1.0"?><COLLADA version="1.4.1"><library_geometries><geometry id="t"><mesh>
<source id="t-p"><float_array id="t-pa" count="9">0 0 0 1 0 0 0 1 0</float_array><technique_common><accessor source="#t-pa" count="3" stride="3"><param name="X" type="float"/><param name="Y" type="float"/><param name="Z" type="float"/></accessor></technique_common></source>
<vertices id="t-v"><input semantic="POSITION" source="#t-p"/></vertices>
<triangles count="1"><input semantic="VERTEX" source="#t-v" offset="0"/><p>0 1 2</p></triangles>
</mesh></geometry></library_geometries>
<library_visual_scenes><visual_scene id="s"><node><instance_geometry url="#t"/></node></visual_scene></library_visual_scenes>
<scene><instance_visual_scene url="#s"/></scene></COLLADA>"##;

/// Small corpus files of varied shape (read in place, never copied).
const CORPUS_SEEDS: &[&str] = &[
    "three.js/examples/models/collada/test/polygons.dae",
    "three.js/examples/models/collada/test/polygons_concave.dae",
    "pycollada/collada/tests/data/tristrips.dae",
    "pycollada/collada/tests/data/trifans.dae",
    "assimp/test/models/Collada/cameras.dae",
    "assimp/test/models/Collada/cube_with_2UVs.DAE",
    "assimp/test/models/Collada/box_nested_animation.dae",
    "magnum-plugins/src/MagnumPlugins/AssimpImporter/Test/camera-light-referenced-by-two-nodes.dae",
];

fn corpus_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/corpus")
}

/// Where failing inputs are written.
fn output_dir() -> PathBuf {
    Path::new(env!("CARGO_TARGET_TMPDIR"))
        .parent()
        .unwrap_or(Path::new("target"))
        .join("test-output/hostile")
}

/// `doc` with its positions and indices moved into DTD entities (and a comment with a
/// non-ASCII character in the internal subset, which once tripped the entity guard).
fn entities(doc: &str) -> String {
    doc.replacen(
        "<COLLADA",
        "<!DOCTYPE COLLADA [<!-- Ünïcode --><!ENTITY v \"0 0 0 1 0 0 0 1 0\"><!ENTITY i '0 1 2'>]>\n<COLLADA",
        1,
    )
    .replace(">0 0 0 1 0 0 0 1 0<", ">&v;<")
    .replace("<p>0 1 2</p>", "<p>&i;</p>")
}

fn utf16le(text: &str) -> Vec<u8> {
    let mut out = vec![0xff, 0xfe];
    for u in text.encode_utf16() {
        out.extend_from_slice(&u.to_le_bytes());
    }
    out
}

/// (name, path it is cooked as, bytes) of every seed.
fn seeds() -> Vec<(String, PathBuf, Vec<u8>)> {
    let mut out = vec![
        (
            "scene".to_string(),
            PathBuf::from("hostile-input/scene.dae"),
            SCENE.as_bytes().to_vec(),
        ),
        (
            "shared".to_string(),
            PathBuf::from("hostile-input/shared.dae"),
            SHARED.as_bytes().to_vec(),
        ),
        (
            "triangle".to_string(),
            PathBuf::from("hostile-input/triangle.dae"),
            TRIANGLE.as_bytes().to_vec(),
        ),
        (
            "triangle-utf16".to_string(),
            PathBuf::from("hostile-input/triangle-utf16.dae"),
            utf16le(TRIANGLE),
        ),
        (
            "entities".to_string(),
            PathBuf::from("hostile-input/entities.dae"),
            entities(TRIANGLE).into_bytes(),
        ),
    ];
    let corpus = corpus_dir();
    for rel in CORPUS_SEEDS {
        let path = corpus.join(rel);
        match std::fs::read(&path) {
            Ok(bytes) => out.push((rel.to_string(), path, bytes)),
            Err(e) => panic!(
                "{}: cannot read a corpus seed ({e}); ../shared/corpus must sit beside the checkout",
                path.display()
            ),
        }
    }
    out
}

// ---------------------------------------------------------------------------------------------
// Cooking under a watchdog

#[derive(Debug)]
enum Outcome {
    Pack(Vec<u8>),
    Refused(String),
    Panicked(String),
    Hung,
}

fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into())
}

/// Cooks `bytes` as `path` in memory on a thread of its own (the default 2 MiB stack, as the
/// cooker's worker threads have), under `catch_unwind`, for at most [`WATCHDOG`].
fn cook(path: &Path, bytes: Vec<u8>) -> Outcome {
    let (tx, rx) = mpsc::channel();
    let path = path.to_path_buf();
    let spawned = std::thread::Builder::new()
        .name("hostile-cook".into())
        .spawn(move || {
            let result = catch_unwind(AssertUnwindSafe(|| {
                cook_bytes(&path, bytes, [0; 32], &Settings::default(), &Timings::new())
            }));
            let outcome = match result {
                Ok(Ok((pack, _warnings))) => Outcome::Pack(pack),
                Ok(Err(e)) => Outcome::Refused(e.to_string()),
                Err(payload) => Outcome::Panicked(panic_message(payload.as_ref())),
            };
            let _ = tx.send(outcome);
        });
    if let Err(e) = spawned {
        return Outcome::Panicked(format!("cannot spawn a thread: {e}"));
    }
    match rx.recv_timeout(WATCHDOG) {
        Ok(outcome) => outcome,
        Err(mpsc::RecvTimeoutError::Timeout) => Outcome::Hung,
        // The thread died without sending: a panic that escaped catch_unwind (an abort would
        // end the process instead).
        Err(mpsc::RecvTimeoutError::Disconnected) => {
            Outcome::Panicked("the cook thread died".into())
        }
    }
}

/// A copy of some bytes at a 16-byte aligned address, as `shadelab_format::access` needs (a
/// memory map is page aligned; a `Vec<u8>` need not be).
struct Aligned {
    buf: Vec<u8>,
    start: usize,
    len: usize,
}

impl std::ops::Deref for Aligned {
    type Target = [u8];
    fn deref(&self) -> &[u8] {
        &self.buf[self.start..self.start + self.len]
    }
}

fn aligned(bytes: &[u8]) -> Aligned {
    let mut buf = vec![0u8; bytes.len() + 16];
    let start = buf.as_ptr().align_offset(16);
    buf[start..start + bytes.len()].copy_from_slice(bytes);
    Aligned {
        buf,
        start,
        len: bytes.len(),
    }
}

// ---------------------------------------------------------------------------------------------
// Walking a pack

/// What walking every blob, reference and index of a pack found.
#[derive(Debug, Default)]
struct Walk {
    /// Structural problems: a reference or blob length out of range.
    problems: Vec<String>,
    /// Index values not below their mesh's vertex count.
    bad_index_values: u64,
    /// Non-finite vertex or bound values.
    non_finite: u64,
    indices_read: u64,
}

fn floats(bytes: &[u8]) -> impl Iterator<Item = f32> + '_ {
    bytes
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
}

fn walk(pack: &ArchivedPack) -> Walk {
    let mut w = Walk::default();
    let n_nodes = pack.nodes.len() as u64;
    let n_textures = pack.textures.len() as u64;
    let n_materials = pack.materials.len() as u64;
    for (i, node) in pack.nodes.iter().enumerate() {
        let p = node.parent.to_native();
        if p != NONE && u64::from(p) >= i as u64 {
            w.problems.push(format!("node {i}: parent {p}"));
        }
    }
    for (i, m) in pack.meshes.iter().enumerate() {
        let v = u64::from(m.vertex_count.to_native());
        let stream = |name: &str, bytes: &[u8], per_vertex: u64, w: &mut Walk| {
            if (bytes.len() as u64) < v * per_vertex {
                w.problems.push(format!(
                    "mesh {i} {name}: {} bytes for {v} vertices",
                    bytes.len()
                ));
            }
            let n = (v * per_vertex).min(bytes.len() as u64) as usize;
            w.non_finite += floats(&bytes[..n]).filter(|x| !x.is_finite()).count() as u64;
        };
        stream("positions", m.positions.as_bytes(), 12, &mut w);
        stream("normals", m.normals.as_bytes(), 12, &mut w);
        if let Some(t) = m.tangents.as_ref() {
            stream("tangents", t.as_bytes(), 16, &mut w);
        }
        if let Some(t) = m.uvs.as_ref() {
            stream("uvs", t.as_bytes(), 8, &mut w);
        }
        let count = u64::from(m.index_count.to_native());
        let bytes = m.indices.as_bytes();
        let size: u64 = match m.index_format {
            ArchivedIndexFormat::U16 => 2,
            ArchivedIndexFormat::U32 => 4,
        };
        if (bytes.len() as u64) < count * size {
            w.problems.push(format!(
                "mesh {i} indices: {} bytes for {count} indices",
                bytes.len()
            ));
        }
        let n = (count * size).min(bytes.len() as u64) as usize;
        for c in bytes[..n].chunks_exact(size as usize) {
            let index = match size {
                2 => u64::from(u16::from_le_bytes([c[0], c[1]])),
                _ => u64::from(u32::from_le_bytes([c[0], c[1], c[2], c[3]])),
            };
            w.indices_read += 1;
            if index >= v {
                w.bad_index_values += 1;
            }
        }
        for (s, sub) in m.submeshes.iter().enumerate() {
            let end =
                u64::from(sub.first_index.to_native()) + u64::from(sub.index_count.to_native());
            if end > count {
                w.problems
                    .push(format!("mesh {i} submesh {s}: ends at {end} of {count}"));
            }
        }
        let b = m.aabb.get();
        if !b.is_empty() && b.min.iter().chain(&b.max).any(|x| !x.is_finite()) {
            w.non_finite += 1;
        }
    }
    for (i, m) in pack.materials.iter().enumerate() {
        for t in [
            m.diffuse.texture.to_native(),
            m.specular.texture.to_native(),
            m.emission.texture.to_native(),
            m.normal_map.to_native(),
        ] {
            if t != NONE && u64::from(t) >= n_textures {
                w.problems.push(format!("material {i}: texture {t}"));
            }
        }
    }
    for (i, t) in pack.textures.iter().enumerate() {
        if t.mips.is_empty() {
            w.problems.push(format!("texture {i}: no mips"));
        }
        for (level, mip) in t.mips.iter().enumerate() {
            let (mw, mh) = (
                u64::from(mip.width.to_native()),
                u64::from(mip.height.to_native()),
            );
            let need = match t.format {
                format::ArchivedTextureFormat::Bc7Srgb
                | format::ArchivedTextureFormat::Bc5Unorm => mw.div_ceil(4) * mh.div_ceil(4) * 16,
                _ => mw * mh * 4,
            };
            if (mip.data.as_bytes().len() as u64) < need {
                w.problems.push(format!(
                    "texture {i} mip {level}: {} bytes for {mw}×{mh}",
                    mip.data.as_bytes().len()
                ));
            }
        }
    }
    for (i, inst) in pack.mesh_instances.iter().enumerate() {
        if u64::from(inst.node.to_native()) >= n_nodes {
            w.problems.push(format!("instance {i}: node"));
        }
        match pack.meshes.get(inst.mesh.to_native() as usize) {
            None => w.problems.push(format!("instance {i}: mesh")),
            Some(m) if m.submeshes.len() != inst.materials.len() => w
                .problems
                .push(format!("instance {i}: materials per submesh")),
            Some(_) => {}
        }
        for m in inst.materials.iter() {
            if u64::from(m.to_native()) >= n_materials {
                w.problems.push(format!("instance {i}: material {m}"));
            }
        }
    }
    let count_non_finite = |values: &[f32]| values.iter().filter(|v| !v.is_finite()).count() as u64;
    for (i, l) in pack.lights.iter().enumerate() {
        let n = l.node.to_native();
        if n != NONE && u64::from(n) >= n_nodes {
            w.problems.push(format!("light {i}: node {n}"));
        }
        let mut values: Vec<f32> = l.color.iter().map(|v| v.to_native()).collect();
        values.extend(l.direction.iter().map(|v| v.to_native()));
        values.extend([
            l.constant_attenuation.to_native(),
            l.linear_attenuation.to_native(),
            l.quadratic_attenuation.to_native(),
            l.falloff_angle.to_native(),
            l.falloff_exponent.to_native(),
            l.radius.to_native(),
        ]);
        w.non_finite += count_non_finite(&values);
    }
    for (i, c) in pack.cameras.iter().enumerate() {
        let n = c.node.to_native();
        if n != NONE && u64::from(n) >= n_nodes {
            w.problems.push(format!("camera {i}: node {n}"));
        }
        let mut values: Vec<f32> = c
            .forward
            .iter()
            .chain(c.up.iter())
            .map(|v| v.to_native())
            .collect();
        values.extend([c.znear.to_native(), c.zfar.to_native()]);
        w.non_finite += count_non_finite(&values);
    }
    for n in pack.nodes.iter() {
        for op in n.ops.iter() {
            let values: Vec<f32> = match op {
                format::ArchivedTransformOp::Translate(v)
                | format::ArchivedTransformOp::Scale(v) => {
                    v.iter().map(|x| x.to_native()).collect()
                }
                format::ArchivedTransformOp::Rotate(v) => v.iter().map(|x| x.to_native()).collect(),
                format::ArchivedTransformOp::Matrix(v) => v.iter().map(|x| x.to_native()).collect(),
                format::ArchivedTransformOp::Lookat(v) => v.iter().map(|x| x.to_native()).collect(),
                format::ArchivedTransformOp::Skew(v) => v.iter().map(|x| x.to_native()).collect(),
            };
            w.non_finite += count_non_finite(&values);
        }
    }
    let world = pack.world_aabb.get();
    if !world.is_empty() {
        w.non_finite += count_non_finite(&[world.min, world.max].concat());
    }
    for (i, a) in pack.animations.iter().enumerate() {
        match pack.nodes.get(a.node.to_native() as usize) {
            None => w.problems.push(format!("animation {i}: node")),
            Some(n) if a.op.to_native() as usize >= n.ops.len() => {
                w.problems.push(format!("animation {i}: op"))
            }
            Some(_) => {}
        }
        let stride = u64::from(a.stride.to_native());
        if stride == 0 || a.times.len() as u64 * stride != a.values.len() as u64 {
            w.problems.push(format!("animation {i}: keys and values"));
        }
        let values: Vec<f32> = a
            .times
            .iter()
            .chain(a.values.iter())
            .map(|v| v.to_native())
            .collect();
        w.non_finite += count_non_finite(&values);
    }
    w
}

/// Checks a pack the cooker wrote: it opens, and holds nothing out of range or non-finite.
fn check_cooked(bytes: &[u8]) -> Result<(), String> {
    let bytes = aligned(bytes);
    format::verify_hash(&bytes).map_err(|e| format!("hash: {e}"))?;
    let pack = format::access(&bytes).map_err(|e| format!("access: {e}"))?;
    shadelab_format::check_references(pack).map_err(|e| format!("check_references: {e}"))?;
    // Issue 10: the cooker never writes a pack that the player refuses.
    shadelab_format::check_ranges(pack).map_err(|e| format!("check_ranges: {e}"))?;
    let w = walk(pack);
    if !w.problems.is_empty() || w.bad_index_values > 0 || w.non_finite > 0 {
        return Err(format!(
            "walk: {:?}, {} index values out of range, {} non-finite values",
            w.problems, w.bad_index_values, w.non_finite
        ));
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Mutations

const HOSTILE_NUMBERS: &[&str] = &[
    "4294967295",
    "4294967296",
    "18446744073709551615",
    "99999999999999999999999",
    "-1",
    "-2147483648",
    "0",
    "-0",
    "NaN",
    "nan",
    "inf",
    "-INF",
    "1e39",
    "-3.5e38",
    "1e-46",
    "0x10",
    "1,5",
    "1.#QNAN",
    "",
    "1e",
    "--1",
];

const HOSTILE_VALUES: &[&str] = &[
    "#",
    "",
    "#nope",
    "other.dae#x",
    "#root",
    "#vs",
    "#box",
    "#skin",
    "#fx",
    "#img",
    "%",
    "..",
    "/dev/zero",
    "file:///",
    "\\\\server\\share",
    "UV0",
    "TEXCOORD",
    "VERTEX",
    "Z_UP",
];

const INTERESTING_BYTES: &[u8] = b"<>/\"'=&;#- .0123456789eE\n\t\0\xff\xfe";

/// Applies one to three mutations; returns the result and what was done.
fn mutate(rng: &mut Rng, input: &[u8]) -> (Vec<u8>, String) {
    let mut data = input.to_vec();
    let mut done = Vec::new();
    // Half the mutations keep the XML well formed, so that they reach the lowering.
    let structured = rng.below(2) == 0;
    for _ in 0..1 + rng.below(3) {
        if data.is_empty() {
            data.push(b'<');
        }
        let at = rng.below(data.len());
        let op = if structured {
            *rng.pick(&[4, 5, 6, 8, 9])
        } else {
            rng.below(8)
        };
        match op {
            8 | 9 => {
                // A whole element (from a start tag to its end tag) duplicated or removed.
                let Some((s, e)) = element_span(&data, at) else {
                    continue;
                };
                if op == 8 && data.len() + (e - s) < 1 << 20 {
                    let copy = data[s..e].to_vec();
                    data.splice(e..e, copy);
                    done.push(format!("element {s}..{e} duplicated"));
                } else {
                    data.drain(s..e);
                    done.push(format!("element {s}..{e} removed"));
                }
            }
            0 => {
                let bit = rng.below(8);
                data[at] ^= 1 << bit;
                done.push(format!("flip {at}.{bit}"));
            }
            1 => {
                let n = 1 + rng.below(4);
                for _ in 0..n {
                    let b = if rng.below(2) == 0 {
                        *rng.pick(INTERESTING_BYTES)
                    } else {
                        rng.next() as u8
                    };
                    data.insert(at, b);
                }
                done.push(format!("insert {n} at {at}"));
            }
            2 => {
                let n = (1 + rng.below(16)).min(data.len() - at);
                data.drain(at..at + n);
                done.push(format!("delete {n} at {at}"));
            }
            3 => {
                let n = (1 + rng.below(512)).min(data.len() - at);
                let copies = 1 + rng.below(4);
                if data.len() + n * copies < 1 << 20 {
                    let chunk = data[at..at + n].to_vec();
                    let to = rng.below(data.len() + 1);
                    for _ in 0..copies {
                        data.splice(to..to, chunk.iter().copied());
                    }
                    done.push(format!("duplicate {n} at {at} to {to} x{copies}"));
                }
            }
            4 | 5 => {
                // A number (the next run of digits from `at`, wrapping) replaced.
                let Some(start) = (at..data.len())
                    .chain(0..at)
                    .find(|&i| data[i].is_ascii_digit())
                else {
                    continue;
                };
                let mut s = start;
                while s > 0 && matches!(data[s - 1], b'-' | b'.' | b'0'..=b'9') {
                    s -= 1;
                }
                let mut e = start;
                while e < data.len()
                    && matches!(data[e], b'-' | b'+' | b'.' | b'e' | b'E' | b'0'..=b'9')
                {
                    e += 1;
                }
                let with = *rng.pick(HOSTILE_NUMBERS);
                data.splice(s..e, with.bytes());
                done.push(format!("number {s}..{e} = {with:?}"));
            }
            6 => {
                // An attribute value (the next `="…"` from `at`) replaced.
                let Some(start) = (at..data.len().saturating_sub(1))
                    .find(|&i| data[i] == b'=' && data[i + 1] == b'"')
                else {
                    continue;
                };
                let s = start + 2;
                let Some(len) = data[s..].iter().position(|&b| b == b'"') else {
                    continue;
                };
                let with = if rng.below(2) == 0 {
                    *rng.pick(HOSTILE_NUMBERS)
                } else {
                    *rng.pick(HOSTILE_VALUES)
                };
                data.splice(s..s + len, with.bytes());
                done.push(format!("attribute at {s} = {with:?}"));
            }
            _ if rng.below(4) == 0 => {
                data.truncate(at);
                done.push(format!("truncate at {at}"));
            }
            _ => {
                // A whitespace-separated token removed (a value from a list, an attribute…).
                let s = (0..at)
                    .rev()
                    .find(|&i| data[i] == b' ')
                    .map_or(0, |i| i + 1);
                let e = (at..data.len())
                    .find(|&i| data[i] == b' ')
                    .unwrap_or(data.len());
                data.drain(s..e);
                done.push(format!("token {s}..{e} removed"));
            }
        }
    }
    (data, done.join(", "))
}

/// The span of the element whose start tag is the first at or after `at`: to its `/>`, or to
/// the first `</name>` after it (nesting of the same name is not tracked; good enough).
fn element_span(data: &[u8], at: usize) -> Option<(usize, usize)> {
    let s = (at..data.len().saturating_sub(1))
        .find(|&i| data[i] == b'<' && data[i + 1].is_ascii_alphabetic())?;
    let name_end =
        (s + 1..data.len()).find(|&i| !data[i].is_ascii_alphanumeric() && data[i] != b'_')?;
    let name = &data[s + 1..name_end];
    let gt = (name_end..data.len()).find(|&i| data[i] == b'>')?;
    if data[gt - 1] == b'/' {
        return Some((s, gt + 1));
    }
    let close: Vec<u8> = [b"</".as_slice(), name, b">"].concat();
    let e = data[gt..]
        .windows(close.len())
        .position(|w| w == close.as_slice())?;
    Some((s, gt + e + close.len()))
}

/// Writes a failing input for replay; returns where.
fn save(name: &str, index: usize, ext: &str, bytes: &[u8]) -> PathBuf {
    let dir = output_dir();
    let _ = std::fs::create_dir_all(&dir);
    let file = dir.join(format!("{}-{index}.{ext}", name.replace(['/', '\\'], "_")));
    let _ = std::fs::write(&file, bytes);
    file
}

/// Mutations per seed document.
const COLLADA_MUTATIONS: usize = 2500;

#[test]
fn collada_mutation_smoke() {
    let mut failures = Vec::new();
    // (packs, malformed XML, other refusals) per seed
    let mut tally: BTreeMap<String, (usize, usize, usize)> = BTreeMap::new();
    for (k, (name, path, bytes)) in seeds().into_iter().enumerate() {
        // The seed itself must cook (or be refused cleanly, for a corpus file).
        let seed_outcome = cook(&path, bytes.clone());
        if ["scene", "shared", "triangle", "triangle-utf16", "entities"].contains(&name.as_str()) {
            match &seed_outcome {
                Outcome::Pack(p) => {
                    if let Err(e) = check_cooked(p) {
                        failures.push(format!("{name}: the unmutated seed's pack: {e}"));
                    }
                }
                other => failures.push(format!("{name}: the unmutated seed: {other:?}")),
            }
        }
        let mut rng = Rng::new(0x9e37_79b9_7f4a_7c15 ^ (k as u64 + 1));
        let display = path.display().to_string();
        for i in 0..COLLADA_MUTATIONS {
            let (mutated, how) = mutate(&mut rng, &bytes);
            let entry = tally.entry(name.clone()).or_default();
            let failure = match cook(&path, mutated.clone()) {
                Outcome::Pack(p) => {
                    entry.0 += 1;
                    check_cooked(&p).err().map(|e| format!("bad pack: {e}"))
                }
                Outcome::Refused(message) => {
                    if message.contains(": malformed XML: ") {
                        entry.1 += 1;
                    } else {
                        entry.2 += 1;
                    }
                    (!message.contains(&display))
                        .then(|| format!("error does not name the file: {message}"))
                }
                Outcome::Panicked(message) => Some(format!("panic: {message}")),
                Outcome::Hung => Some(format!("no result within {WATCHDOG:?}")),
            };
            if let Some(f) = failure {
                let file = save(&name, i, "dae", &mutated);
                failures.push(format!(
                    "{name} (seed {k}, mutation {i}: {how}): {f}\n    input: {}",
                    file.display()
                ));
            }
        }
    }
    println!("mutations per seed: {COLLADA_MUTATIONS}");
    for (name, (packs, xml, refusals)) in &tally {
        println!("  {name}: {packs} packs, {xml} malformed XML, {refusals} other refusals");
    }
    assert!(
        failures.is_empty(),
        "{} failures:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

// ---------------------------------------------------------------------------------------------
// Pack mutations

/// Damages `bytes` (a pack) in one to three places; sizes change only with the header's length
/// fixed up, so that most damage reaches the archive's validation.
fn damage(rng: &mut Rng, input: &[u8]) -> (Vec<u8>, String) {
    let header = format::HEADER_LEN;
    let mut data = input.to_vec();
    let mut done = Vec::new();
    for _ in 0..1 + rng.below(3) {
        let archive = data.len() - header;
        if archive == 0 {
            break;
        }
        let at = header + rng.below(archive);
        match rng.below(6) {
            0 => {
                let bit = rng.below(8);
                data[at] ^= 1 << bit;
                done.push(format!("flip {at}.{bit}"));
            }
            1 => {
                data[at] = *rng.pick(&[0u8, 0xff, 0x7f, 0x80, 1]);
                done.push(format!("byte {at}"));
            }
            2 | 3 => {
                // An aligned word: lengths, offsets, counts and indices live in these.
                let at = header + (rng.below(archive) & !3);
                if at + 4 <= data.len() {
                    let len = data.len() as u32;
                    let old = u32::from_le_bytes(data[at..at + 4].try_into().unwrap());
                    let value = *rng.pick(&[
                        0,
                        1,
                        u32::MAX,
                        0x7fff_ffff,
                        0x8000_0000,
                        len,
                        len / 2,
                        old.wrapping_add(4),
                        old.wrapping_sub(4),
                        old.wrapping_mul(2),
                        0x0001_0000,
                    ]);
                    data[at..at + 4].copy_from_slice(&value.to_le_bytes());
                    done.push(format!("word {at} = {value:#x}"));
                }
            }
            4 => {
                let n = (1 + rng.below(64)).min(data.len() - at);
                data.drain(at..at + n);
                done.push(format!("delete {n} at {at}"));
            }
            _ => {
                let n = 1 + rng.below(64);
                for _ in 0..n {
                    data.insert(at, rng.next() as u8);
                }
                done.push(format!("insert {n} at {at}"));
            }
        }
    }
    if rng.below(4) != 0 {
        // Keep the header's length true, so the archive itself is what is judged.
        let len = (data.len() - header) as u64;
        data[16..24].copy_from_slice(&len.to_le_bytes());
    }
    (data, done.join(", "))
}

/// Damaged packs per base pack.
const PACK_MUTATIONS: usize = 5000;

#[test]
fn pack_mutation_smoke() {
    let bases: Vec<(&str, Vec<u8>)> = [("scene", SCENE), ("shared", SHARED)]
        .into_iter()
        .map(|(name, doc)| {
            let path = PathBuf::from(format!("hostile-input/{name}.dae"));
            match cook(&path, doc.as_bytes().to_vec()) {
                Outcome::Pack(p) => (name, p),
                other => panic!("{name}: the base scene does not cook: {other:?}"),
            }
        })
        .collect();
    let mut failures = Vec::new();
    let (mut refused, mut inconsistent, mut accepted) = (0usize, 0usize, 0usize);
    let (mut bad_index_packs, mut bad_index_values, mut non_finite_packs) = (0usize, 0u64, 0usize);
    for (k, (name, base)) in bases.iter().enumerate() {
        let mut rng = Rng::new(0xdead_beef_cafe_f00d ^ (k as u64 + 1));
        for i in 0..PACK_MUTATIONS {
            let (bytes, how) = damage(&mut rng, base);
            let bytes = aligned(&bytes);
            let result = catch_unwind(AssertUnwindSafe(|| -> Result<Option<Walk>, String> {
                let Ok(pack) = format::access(&bytes) else {
                    return Ok(None);
                };
                if shadelab_format::check_references(pack).is_err() {
                    return Err(String::new());
                }
                let w = walk(pack);
                // The runtime's CPU side must take whatever passed its checks.
                let mut scene = shadelab_runtime::scene::Scene::from_pack(pack);
                scene.update(0.75);
                let _ = scene.view_or_default(0, 16.0 / 9.0);
                let _ = scene.instance_bounds();
                Ok(Some(w))
            }));
            let failure = match result {
                Ok(Ok(None)) => {
                    refused += 1;
                    None
                }
                Ok(Err(_)) => {
                    inconsistent += 1;
                    None
                }
                Ok(Ok(Some(w))) => {
                    accepted += 1;
                    if w.bad_index_values > 0 {
                        bad_index_packs += 1;
                        bad_index_values += w.bad_index_values;
                    }
                    if w.non_finite > 0 {
                        non_finite_packs += 1;
                    }
                    (!w.problems.is_empty()).then(|| {
                        format!(
                            "accepted by access and check_references, yet: {:?}",
                            w.problems
                        )
                    })
                }
                Err(payload) => Some(format!("panic: {}", panic_message(payload.as_ref()))),
            };
            if let Some(f) = failure {
                let file = save(&format!("{name}-pack"), i, "pack", &bytes);
                failures.push(format!(
                    "{name} pack (seed {k}, mutation {i}: {how}): {f}\n    input: {}",
                    file.display()
                ));
            }
        }
    }
    println!(
        "damaged packs: {} refused by access, {} by check_references, {} accepted \
         ({} with {} index values out of range, {} with non-finite values)",
        refused, inconsistent, accepted, bad_index_packs, bad_index_values, non_finite_packs
    );
    assert_eq!(refused + inconsistent + accepted, 2 * PACK_MUTATIONS);
    assert!(
        failures.is_empty(),
        "{} failures:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

// ---------------------------------------------------------------------------------------------
// Named hard cases

/// A document of one `<geometry id="g">` whose mesh is `mesh`, instanced once. The
/// surroundings come from the test kit's writer; `mesh`, the deliberately broken part, is
/// written as given.
fn with_mesh(mesh: &str) -> String {
    let mut d = Document::in_memory(FloatStyle::Exact, &Asset::metres("Y_UP"));
    d.library("library_geometries").geometry("g", "g");
    d.xml.line(mesh);
    d.end_geometry().end();
    d.visual_scene("s")
        .node("n")
        .instance_geometry("g", &[])
        .end()
        .end_visual_scene()
        .scene("s");
    d.into_string()
}

/// A `<source id>` over a float_array with the given text and attributes.
fn source(id: &str, array_count: &str, values: &str, accessor: &str) -> String {
    format!(
        r##"<source id="{id}"><float_array id="{id}-a" count="{array_count}">{values}</float_array>
<technique_common><accessor source="#{id}-a" {accessor}><param name="X" type="float"/><param name="Y" type="float"/><param name="Z" type="float"/></accessor></technique_common></source>
<vertices id="{id}-v"><input semantic="POSITION" source="#{id}"/></vertices>"##
    )
}

fn refused(name: &str, doc: impl Into<Vec<u8>>) -> String {
    let path = PathBuf::from(format!("hostile-input/{name}.dae"));
    match cook(&path, doc.into()) {
        Outcome::Refused(message) => {
            assert!(
                message.starts_with(&format!("{}:", path.display())),
                "{message}"
            );
            message
        }
        other => panic!("{name}: expected a refusal, got {other:?}"),
    }
}

/// The pack of a document that must cook.
fn cooked(name: &str, doc: impl Into<Vec<u8>>) -> Vec<u8> {
    let path = PathBuf::from(format!("hostile-input/{name}.dae"));
    match cook(&path, doc.into()) {
        Outcome::Pack(p) => {
            check_cooked(&p).unwrap_or_else(|e| panic!("{name}: {e}"));
            p
        }
        other => panic!("{name}: expected a pack, got {other:?}"),
    }
}

/// (vertices, triangles) of each mesh of a pack.
fn mesh_counts(pack: &[u8]) -> Vec<(u32, u32)> {
    let bytes = aligned(pack);
    let pack = format::access(&bytes).unwrap();
    pack.meshes
        .iter()
        .map(|m| (m.vertex_count.to_native(), m.index_count.to_native() / 3))
        .collect()
}

/// The area of the triangles of the first mesh of a pack.
fn mesh_area(pack: &[u8]) -> f64 {
    let bytes = aligned(pack);
    let pack = format::access(&bytes).unwrap();
    let m = &pack.meshes[0];
    let p: Vec<f32> = floats(m.positions.as_bytes()).collect();
    let ib = m.indices.as_bytes();
    let index = |k: usize| match m.index_format {
        ArchivedIndexFormat::U16 => u16::from_le_bytes([ib[2 * k], ib[2 * k + 1]]) as usize,
        ArchivedIndexFormat::U32 => {
            u32::from_le_bytes([ib[4 * k], ib[4 * k + 1], ib[4 * k + 2], ib[4 * k + 3]]) as usize
        }
    };
    let at = |v: usize| [p[3 * v] as f64, p[3 * v + 1] as f64, p[3 * v + 2] as f64];
    (0..m.index_count.to_native() as usize / 3)
        .map(|t| {
            let [a, b, c] = [at(index(3 * t)), at(index(3 * t + 1)), at(index(3 * t + 2))];
            let (u, v) = (
                [b[0] - a[0], b[1] - a[1], b[2] - a[2]],
                [c[0] - a[0], c[1] - a[1], c[2] - a[2]],
            );
            let n = [
                u[1] * v[2] - u[2] * v[1],
                u[2] * v[0] - u[0] * v[2],
                u[0] * v[1] - u[1] * v[0],
            ];
            0.5 * (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt()
        })
        .sum()
}

const TRI: &str = "0 0 0 1 0 0 0 1 0";

#[test]
fn count_u32_max_is_an_error_not_an_allocation() {
    let tris = r##"<triangles count="1"><input semantic="VERTEX" source="#p-v" offset="0"/><p>0 1 2</p></triangles>"##;
    let m = refused(
        "count-array",
        with_mesh(&format!(
            "{}{tris}",
            source("p", "4294967295", TRI, r#"count="3" stride="3""#)
        )),
    );
    assert!(
        m.contains("float_array[@id=p-a]: count=\"4294967295\" but the array holds 9 values"),
        "{m}"
    );
    let m = refused(
        "count-accessor",
        with_mesh(&format!(
            "{}{tris}",
            source("p", "9", TRI, r#"count="4294967295" stride="3""#)
        )),
    );
    assert!(
        m.contains("accessor: count=\"4294967295\" with stride 3"),
        "{m}"
    );
    assert!(m.contains("but <float_array> holds 9"), "{m}");
    let m = refused(
        "count-triangles",
        with_mesh(&format!(
            "{}{}",
            source("p", "9", TRI, r#"count="3" stride="3""#),
            tris.replace("count=\"1\"", "count=\"4294967295\"")
        )),
    );
    assert!(
        m.contains("count=\"4294967295\" but the element holds 1"),
        "{m}"
    );
}

#[test]
fn stride_zero_is_an_error() {
    let m = refused(
        "stride-zero",
        with_mesh(&format!(
            "{}<triangles count=\"1\"><input semantic=\"VERTEX\" source=\"#p-v\" offset=\"0\"/><p>0 1 2</p></triangles>",
            source("p", "9", TRI, r#"count="3" stride="0""#)
        )),
    );
    assert!(m.contains("accessor: stride=\"0\""), "{m}");
}

/// Ten million indices, from a file of a few kilobytes: internal entities of the DTD expand
/// into the `<p>` (each reference expands to 255 entity references at most, roxmltree's
/// billion-laughs guard).
fn entity_indices(top_refs: usize) -> String {
    // 60 triangles (180 indices) per e1, 254 e1 per e2: 45 720 indices per e2.
    let e1 = "0 1 2 ".repeat(60);
    let e2 = "&e1;".repeat(254);
    let p = "&e2;".repeat(top_refs);
    let doc = with_mesh(&format!(
        "{}<triangles count=\"{}\"><input semantic=\"VERTEX\" source=\"#p-v\" offset=\"0\"/><p>{p}</p></triangles>",
        source("p", "9", TRI, r#"count="3" stride="3""#),
        top_refs * 45_720 / 3
    ));
    doc.replacen(
        "<COLLADA",
        &format!("<!DOCTYPE COLLADA [<!ENTITY e1 \"{e1}\"><!ENTITY e2 \"{e2}\">]>\n<COLLADA"),
        1,
    )
}

#[test]
fn ten_million_indices_from_a_small_file() {
    // 219 × 45 720 = 10 012 680 indices in a file of under 4 kB.
    let doc = entity_indices(219);
    assert!(doc.len() < 4000, "{}", doc.len());
    let pack = cooked("ten-million", doc);
    // Every triangle is the same one: it welds to 3 vertices; the duplicates are kept.
    assert_eq!(mesh_counts(&pack), [(3, 3_337_560)]);
}

#[test]
fn entity_expansion_bombs_are_refused() {
    // The same entities referenced 100 000 times: 4.6 billion indices (9 GB of text) from
    // 400 kB. Expanding that is not an option.
    let m = refused("entity-bomb", entity_indices(100_000));
    assert!(m.contains("entit"), "{m}");
}

#[test]
fn ten_million_indices_written_out() {
    // Written out in full (20 MB of `<p>`), against three positions: bounded and linear.
    let p = "0 1 2 ".repeat(3_333_334);
    let doc = with_mesh(&format!(
        "{}<triangles count=\"3333334\"><input semantic=\"VERTEX\" source=\"#p-v\" offset=\"0\"/><p>{p}</p></triangles>",
        source("p", "9", TRI, r#"count="3" stride="3""#),
    ));
    let pack = cooked("ten-million-text", doc);
    assert_eq!(mesh_counts(&pack), [(3, 3_333_334)]);
}

#[test]
fn a_small_count_with_a_huge_claim_is_refused() {
    let m = refused(
        "claim",
        with_mesh(&format!(
            "{}<triangles count=\"10000000\"><input semantic=\"VERTEX\" source=\"#p-v\" offset=\"0\"/><p>0 1 2</p></triangles>",
            source("p", "9", TRI, r#"count="3" stride="3""#),
        )),
    );
    assert!(
        m.contains("count=\"10000000\" but the element holds 1"),
        "{m}"
    );
}

#[test]
fn deeply_nested_nodes_are_a_clear_error() {
    let depth = 100_000;
    let doc = TRIANGLE.replace(
        "<node><instance_geometry url=\"#t\"/></node>",
        &format!(
            "{}<instance_geometry url=\"#t\"/>{}",
            "<node>".repeat(depth),
            "</node>".repeat(depth)
        ),
    );
    let m = refused("deep", doc);
    assert!(m.contains("nested deeper than"), "{m}");
}

/// A `<polygons>` of one polygon of `n` corners at radius 1000, or alternately 1000 and 999 (a
/// star, concave at every other corner).
fn big_polygon(n: usize, star: bool) -> String {
    let mut pos = String::with_capacity(n * 30);
    for i in 0..n {
        let a = std::f64::consts::TAU * i as f64 / n as f64;
        let r = if star && i % 2 == 1 { 999.0 } else { 1000.0 };
        pos.push_str(&format!("{:.4} {:.4} 0 ", r * a.cos(), r * a.sin()));
    }
    let p: String = (0..n).map(|i| format!("{i} ")).collect();
    with_mesh(&format!(
        "{}<polygons count=\"1\"><input semantic=\"VERTEX\" source=\"#p-v\" offset=\"0\"/><p>{p}</p></polygons>",
        source("p", &(3 * n).to_string(), &pos, &format!("count=\"{n}\" stride=\"3\"")),
    ))
}

#[test]
fn a_polygon_of_a_million_corners() {
    let n = 1_000_000usize;
    // Convex: fanned from its first corner. The slivers next to that corner have no area at
    // f32 precision and are dropped; the rest covers the polygon.
    let pack = cooked("million-polygon", big_polygon(n, false));
    let counts = mesh_counts(&pack);
    assert!(
        counts[0].0 as usize <= n && counts[0].1 as usize <= n - 2,
        "{counts:?}"
    );
    let polygon = 0.5 * n as f64 * 1e6 * (std::f64::consts::TAU / n as f64).sin();
    let area = mesh_area(&pack);
    assert!(
        (area - polygon).abs() < 1e-4 * polygon,
        "{area} against {polygon}"
    );
    // Concave at half a million corners: ear clipping runs out of its work budget (bounded
    // time) and the rest is fanned, with a warning; triangles without area are dropped.
    let pack = cooked("million-star", big_polygon(n, true));
    let counts = mesh_counts(&pack);
    assert_eq!(counts.len(), 1);
    assert_eq!(counts[0].0 as usize, n);
    let triangles = counts[0].1 as usize;
    assert!(
        triangles <= n - 2 && triangles > n - 2 - n / 1000,
        "{triangles}"
    );
    let bytes = aligned(&pack);
    let pack = format::access(&bytes).unwrap();
    assert!(
        pack.warnings
            .iter()
            .any(|w| w.contains("1 polygons could not be ear-clipped")),
        "{:?}",
        pack.warnings
    );
}

#[test]
fn a_fan_of_a_million_triangles() {
    // One vertex shared by a million triangles (meshopt's vertex cache optimisation is
    // quadratic in such a valence; the cooker skips it there).
    let n = 1_000_002usize;
    let mut pos = String::from("0 0 0 ");
    for i in 1..n {
        let a = std::f64::consts::PI * i as f64 / n as f64;
        pos.push_str(&format!(
            "{:.5} {:.5} 0 ",
            1000.0 * a.cos(),
            1000.0 * a.sin()
        ));
    }
    let p: String = (0..n).map(|i| format!("{i} ")).collect();
    let doc = with_mesh(&format!(
        "{}<trifans count=\"1\"><input semantic=\"VERTEX\" source=\"#p-v\" offset=\"0\"/><p>{p}</p></trifans>",
        source("p", &(3 * n).to_string(), &pos, &format!("count=\"{n}\" stride=\"3\"")),
    ));
    let pack = cooked("million-fan", doc);
    assert_eq!(mesh_counts(&pack), [(n as u32, n as u32 - 2)]);
}

/// Byte ranges of the number tokens of `doc` (outside tags' names).
fn numbers(doc: &str) -> Vec<(usize, usize)> {
    let b = doc.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let starts = (b[i].is_ascii_digit()
            || (b[i] == b'-' && b.get(i + 1).is_some_and(u8::is_ascii_digit)))
            && (i == 0 || matches!(b[i - 1], b' ' | b'>' | b'"' | b'\n' | b'\t'));
        if starts {
            let s = i;
            i += 1;
            while i < b.len() && matches!(b[i], b'-' | b'+' | b'.' | b'e' | b'E' | b'0'..=b'9') {
                i += 1;
            }
            if i >= b.len() || matches!(b[i], b' ' | b'<' | b'"' | b'\n' | b'\t') {
                out.push((s, i));
            }
        } else {
            i += 1;
        }
    }
    out
}

#[test]
fn nan_in_every_number() {
    // One number at a time: every position of the rich scene.
    let spans = numbers(SCENE);
    assert!(spans.len() > 400, "{}", spans.len());
    let path = PathBuf::from("hostile-input/nan.dae");
    let mut failures = Vec::new();
    let (mut packs, mut refusals) = (0, 0);
    for (i, &(s, e)) in spans.iter().enumerate() {
        let doc = format!("{}NaN{}", &SCENE[..s], &SCENE[e..]);
        match cook(&path, doc.clone().into_bytes()) {
            Outcome::Pack(p) => {
                packs += 1;
                if let Err(e) = check_cooked(&p) {
                    failures.push(format!("number {i} at {s}: {e}"));
                }
            }
            Outcome::Refused(m) if m.starts_with("hostile-input/nan.dae:") => refusals += 1,
            other => {
                let file = save("nan", i, "dae", doc.as_bytes());
                failures.push(format!("number {i} at {s}: {other:?} ({})", file.display()));
            }
        }
    }
    println!("NaN one at a time: {packs} packs, {refusals} refusals");
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    // All at once: refused, naming the first NaN position.
    let mut doc = String::new();
    let mut last = 0;
    for &(s, e) in &spans {
        doc.push_str(&SCENE[last..s]);
        doc.push_str("NaN");
        last = e;
    }
    doc.push_str(&SCENE[last..]);
    let m = refused("nan-everywhere", doc);
    assert!(m.contains("NaN"), "{m}");
}

#[test]
fn duplicate_ids_stay_linear() {
    // 50 000 distinct ids, then 50 000 duplicates of the last one: finding "the first element
    // with that id" once per duplicate would be quadratic.
    let n = 50_000;
    let mut extra = String::new();
    for i in 0..n {
        extra.push_str(&format!("<node id=\"n{i}\"/>"));
    }
    for _ in 0..n {
        extra.push_str(&format!("<node id=\"n{}\"/>", n - 1));
    }
    let doc = TRIANGLE.replace(
        "<node><instance_geometry",
        &format!("{extra}<node><instance_geometry"),
    );
    let pack = cooked("duplicate-ids", doc);
    assert_eq!(mesh_counts(&pack), [(3, 1)]);
}

#[test]
fn animation_resampling_is_bounded_across_the_document() {
    // 400 Bézier channels of one segment from 0 to 10^9 s, each on its own node, a few
    // hundred bytes apiece: without a document-wide budget each would resample to a million
    // keys (400 million in all).
    let channels = 400;
    let mut nodes = String::new();
    let mut animations = String::new();
    for i in 0..channels {
        nodes.push_str(&format!(
            "<node id=\"n{i}\"><translate sid=\"t\">0 0 0</translate></node>"
        ));
        animations.push_str(&format!(
            r##"<animation><source id="i{i}"><float_array id="i{i}a" count="2">0 1e9</float_array><technique_common><accessor source="#i{i}a" count="2"><param name="TIME" type="float"/></accessor></technique_common></source>
<source id="o{i}"><float_array id="o{i}a" count="2">0 1</float_array><technique_common><accessor source="#o{i}a" count="2"><param name="X" type="float"/></accessor></technique_common></source>
<source id="c{i}"><float_array id="c{i}a" count="2">0 1</float_array><technique_common><accessor source="#c{i}a" count="2"><param name="X" type="float"/></accessor></technique_common></source>
<source id="b{i}"><Name_array id="b{i}a" count="2">BEZIER BEZIER</Name_array><technique_common><accessor source="#b{i}a" count="2"><param name="INTERPOLATION" type="Name"/></accessor></technique_common></source>
<sampler id="s{i}"><input semantic="INPUT" source="#i{i}"/><input semantic="OUTPUT" source="#o{i}"/><input semantic="IN_TANGENT" source="#c{i}"/><input semantic="OUT_TANGENT" source="#c{i}"/><input semantic="INTERPOLATION" source="#b{i}"/></sampler>
<channel source="#s{i}" target="n{i}/t.X"/></animation>"##
        ));
    }
    let doc = TRIANGLE
        .replace(
            "<node><instance_geometry",
            &format!("{nodes}<node><instance_geometry"),
        )
        .replace(
            "<library_visual_scenes>",
            &format!(
                "<library_animations>{animations}</library_animations><library_visual_scenes>"
            ),
        );
    let pack = cooked("resample-bomb", doc);
    let bytes = aligned(&pack);
    let pack = format::access(&bytes).unwrap();
    // The first channels take the budget; the rest are skipped with one warning.
    assert!(
        !pack.animations.is_empty() && pack.animations.len() < channels,
        "{}",
        pack.animations.len()
    );
    let values: usize = pack
        .animations
        .iter()
        .map(|a| a.times.len() + a.values.len())
        .sum();
    assert!(
        values <= 2 * shadelab_cooker::collada::animation::ANIMATION_VALUES_BUDGET,
        "{values}"
    );
    assert!(
        pack.warnings.iter().any(|w| w.contains("budget")),
        "{:?}",
        pack.warnings
    );
}

#[test]
fn an_animated_node_instanced_a_hundred_thousand_times() {
    // A library node with a 2 000-key channel, instanced 2^17 times through a binary tree of
    // instance_node: every copy would get its own copy of the curve (260 million keys).
    let keys = 2000;
    let times: String = (0..keys).map(|k| format!("{k} ")).collect();
    let mut library =
        String::from("<node id=\"leaf\"><translate sid=\"t\">0 0 0</translate></node>");
    for level in 0..17 {
        let below = if level == 0 {
            "leaf".to_string()
        } else {
            format!("l{}", level - 1)
        };
        library.push_str(&format!(
            "<node id=\"l{level}\"><instance_node url=\"#{below}\"/><instance_node url=\"#{below}\"/></node>"
        ));
    }
    let animation = format!(
        r##"<library_animations><animation><source id="in"><float_array id="in-a" count="{keys}">{times}</float_array><technique_common><accessor source="#in-a" count="{keys}"><param name="TIME" type="float"/></accessor></technique_common></source>
<source id="out"><float_array id="out-a" count="{keys}">{times}</float_array><technique_common><accessor source="#out-a" count="{keys}"><param name="X" type="float"/></accessor></technique_common></source>
<sampler id="smp"><input semantic="INPUT" source="#in"/><input semantic="OUTPUT" source="#out"/></sampler>
<channel source="#smp" target="leaf/t.X"/></animation></library_animations>"##
    );
    let doc = TRIANGLE
        .replace(
            "<node><instance_geometry",
            "<node><instance_node url=\"#l16\"/></node><node><instance_geometry",
        )
        .replace(
            "<library_visual_scenes>",
            &format!("<library_nodes>{library}</library_nodes>{animation}<library_visual_scenes>"),
        );
    let pack = cooked("instanced-animation", doc);
    let bytes = aligned(&pack);
    let pack = format::access(&bytes).unwrap();
    let values: usize = pack
        .animations
        .iter()
        .map(|a| a.times.len() + a.values.len())
        .sum();
    assert!(
        values <= 2 * shadelab_cooker::collada::animation::ANIMATION_VALUES_BUDGET,
        "{values}"
    );
    assert!(
        pack.warnings.iter().any(|w| w.contains("budget")),
        "{:?}",
        pack.warnings
    );
}

#[test]
fn extreme_coordinates_stay_finite() {
    let light = r##"<library_lights><light id="l"><technique_common><point><color>1 1 1</color><quadratic_attenuation>0.5</quadratic_attenuation></point></technique_common></light></library_lights>
<library_cameras><camera id="c"><optics><technique_common><perspective><yfov>40</yfov><znear>1e37</znear><zfar>3e38</zfar></perspective></technique_common></optics></camera>
<camera id="o"><optics><technique_common><orthographic><xmag>3e38</xmag><znear>1</znear><zfar>1e38</zfar></orthographic></technique_common></optics></camera></library_cameras>"##;
    let with = |asset: &str, positions: &str, node: &str| {
        TRIANGLE
            .replace(
                "<COLLADA version=\"1.4.1\">",
                &format!("<COLLADA version=\"1.4.1\"><asset>{asset}</asset>{light}"),
            )
            .replace(">0 0 0 1 0 0 0 1 0<", &format!(">{positions}<"))
            .replace(
                "<node><instance_geometry url=\"#t\"/></node>",
                &format!("<node>{node}<instance_geometry url=\"#t\"/><instance_light url=\"#l\"/><instance_camera url=\"#c\"/><instance_camera url=\"#o\"/></node>"),
            )
    };
    // Finite in the file, out of the player's range once converted to metres (issue 10: the
    // cooker never writes a pack the player refuses): each is an error naming the file and the
    // element, where the cooker once wrote a pack whose values were finite but out of range.
    // Cameras whose planes overflow once in metres.
    let huge = with("<unit meter=\"100\"/>", "0 0 0 3e38 0 0 0 3e38 0", "");
    // Below f32's range once converted: the node's matrix in metres is not finite.
    let tiny = with("<unit meter=\"1e-30\"/>", "0 0 0 1e-20 0 0 0 1e-20 0", "");
    // As wide as f32 allows.
    let wide = with("", "-3e38 0 0 3e38 0 0 0 3e38 0", "");
    // A transform that scales by 1e30.
    let scaled = with(
        "",
        TRI,
        "<scale>1e30 1e30 1e30</scale><translate>3e38 3e38 0</translate>",
    );
    for (name, doc, what) in [
        (
            "huge",
            huge,
            "camera 0 \"c\": znear is 3.4028235e38, outside [-1e8, 1e8]",
        ),
        ("tiny", tiny, "node 0 \"\": local matrix element 0 is NaN"),
        (
            "wide",
            wide,
            "mesh 0 \"t\": bounds min[0] is -3e38, outside [-1e8, 1e8]",
        ),
        (
            "scaled",
            scaled,
            "node 0 \"\": op 0 (scale)[0] is 1e30, outside [-1e8, 1e8]",
        ),
    ] {
        let m = refused(name, doc);
        assert!(
            m.contains(what)
                && m.ends_with("the player would refuse this pack, so none was written"),
            "{name}: {m}"
        );
    }
    // 10 000 km wide, without the cameras: in range, so it cooks, every value finite and in
    // range (checked by `cooked`).
    let pack = cooked(
        "ten-thousand-km",
        TRIANGLE.replace(">0 0 0 1 0 0 0 1 0<", ">-1e7 0 0 1e7 0 0 0 1e7 0<"),
    );
    assert_eq!(mesh_counts(&pack), [(3, 1)]);
}

#[test]
#[cfg(unix)]
fn an_image_that_is_a_fifo_or_a_device_is_a_placeholder_not_a_hang() {
    // Opening a FIFO blocks until someone writes to it: the cache key (which hashes referenced
    // files) and the texture stage once both did, forever.
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("fifo.png");
    let made = std::process::Command::new("mkfifo").arg(&fifo).status();
    if !made.is_ok_and(|s| s.success()) {
        eprintln!("mkfifo is not available: skipped");
        return;
    }
    let doc = SCENE
        .replace("tex/brick%20wall.png", "fifo.png")
        .replace("file:///nonexistent/normal.tga", "/dev/zero");
    let dae = dir.path().join("fifo.dae");
    std::fs::write(&dae, doc).unwrap();
    let (tx, rx) = mpsc::channel();
    let path = dae.clone();
    std::thread::spawn(move || {
        let _ = tx.send(
            shadelab_cooker::build::cook_file(&path, &Settings::default())
                .map_err(|e| e.to_string()),
        );
    });
    let pack = match rx.recv_timeout(WATCHDOG) {
        Ok(Ok(pack)) => pack,
        Ok(Err(e)) => panic!("refused: {e}"),
        Err(_) => panic!("no result within {WATCHDOG:?} (blocked on the FIFO?)"),
    };
    assert_eq!(pack.textures.len(), 2);
    assert!(pack.textures.iter().all(|t| t.placeholder));
    assert!(
        pack.warnings
            .iter()
            .any(|w| w.contains("fifo.png is not a regular file")),
        "{:?}",
        pack.warnings
    );
    assert!(
        pack.warnings
            .iter()
            .any(|w| w.contains("/dev/zero is not a regular file")),
        "{:?}",
        pack.warnings
    );
}
