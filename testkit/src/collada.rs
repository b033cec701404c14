//! The one COLLADA 1.4.1 writer of the workspace's generators and tests: `make_assets` (the
//! bundled scenes), `gen_grid` (100 MB benchmark grids), the reference's analytic floors
//! ([`crate::reference::FlatScene::to_dae`]), the cooker's test cubes (`cooker/tests/common`)
//! and the well-formed parts of the hostile-input documents (`tests/hostile.rs`).
//!
//! Two layers, both streaming into any [`io::Write`] (nothing is held but the stack of open
//! elements, so a 100 MB document costs no memory):
//!
//! - [`Xml`]: elements, one per line, indented two spaces per level; leaves on one line;
//!   text content written in chunks between [`Xml::start_text`] and [`Xml::end_text`]. The
//!   first I/O error is kept and returned by [`Xml::finish`], so callers chain calls freely.
//! - [`Document`]: the COLLADA elements exporters write (asset, libraries, `<source>` arrays,
//!   `<polylist>`/`<triangles>`, profile_COMMON effects with textures and `<bump>` extras,
//!   lights, cameras, LINEAR animations, nodes with transform stacks and instances), laid out
//!   the way the bundled assets are.
//!
//! Numbers: [`FloatStyle::Exporter`] prints at most 6 decimals (what exporters print and the
//! bundled assets hold); [`FloatStyle::Exact`] prints the shortest text that reads back as the
//! same `f32` (for documents whose cooked values must equal a hand-built pack).

use std::io::{self, Write};

/// How [`Document`] prints floats.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FloatStyle {
    /// At most 6 decimals, no trailing zeros, no "-0" ([`exporter_float`]).
    Exporter,
    /// The shortest decimal that reads back as the same `f32` (Rust's `{}`).
    Exact,
}

impl FloatStyle {
    /// `x` as text.
    pub fn format(self, x: f32) -> String {
        match self {
            FloatStyle::Exporter => exporter_float(x),
            FloatStyle::Exact => format!("{x}"),
        }
    }

    /// The values separated by single spaces.
    pub fn list(self, values: &[f32]) -> String {
        let v: Vec<String> = values.iter().map(|x| self.format(*x)).collect();
        v.join(" ")
    }
}

/// A float as exporters print it: at most 6 decimals, no trailing zeros, no "-0".
pub fn exporter_float(x: f32) -> String {
    let s = format!("{:.6}", x);
    let s = s.trim_end_matches('0').trim_end_matches('.');
    match s {
        "-0" | "" => "0".to_string(),
        _ => s.to_string(),
    }
}

/// Integers separated by single spaces.
pub fn int_list<T: std::fmt::Display>(values: impl IntoIterator<Item = T>) -> String {
    let v: Vec<String> = values.into_iter().map(|i| i.to_string()).collect();
    v.join(" ")
}

/// `<tag a="v"...>inner</tag>` as a string, for the small inline elements that sit inside one
/// line (`<diffuse><color>…</color></diffuse>`). `inner` is XML already.
pub fn inline(tag: &str, attrs: &[(&str, &str)], inner: &str) -> String {
    let mut s = String::new();
    s.push('<');
    s.push_str(tag);
    for (k, v) in attrs {
        s.push_str(&format!(" {k}=\"{v}\""));
    }
    if inner.is_empty() {
        s.push_str("/>");
    } else {
        s.push('>');
        s.push_str(inner);
        s.push_str("</");
        s.push_str(tag);
        s.push('>');
    }
    s
}

/// A streaming XML writer: one element per line, two spaces per level.
pub struct Xml<W: Write> {
    out: W,
    /// Open elements and whether their children are indented one level deeper.
    open: Vec<(String, bool)>,
    depth: usize,
    error: Option<io::Error>,
    bytes: u64,
}

impl<W: Write> Xml<W> {
    pub fn new(out: W) -> Xml<W> {
        Xml {
            out,
            open: Vec::new(),
            depth: 0,
            error: None,
            bytes: 0,
        }
    }

    /// Writes raw text (no escaping, no indentation).
    pub fn raw(&mut self, text: &[u8]) -> &mut Self {
        if self.error.is_none() {
            match self.out.write_all(text) {
                Ok(()) => self.bytes += text.len() as u64,
                Err(e) => self.error = Some(e),
            }
        }
        self
    }

    fn indent(&mut self) -> &mut Self {
        const SPACES: [u8; 64] = [b' '; 64];
        let mut n = 2 * self.depth;
        while n > 0 {
            let k = n.min(SPACES.len());
            self.raw(&SPACES[..k]);
            n -= k;
        }
        self
    }

    fn tag(&mut self, tag: &str, attrs: &[(&str, &str)]) -> &mut Self {
        self.raw(b"<").raw(tag.as_bytes());
        for (k, v) in attrs {
            self.raw(b" ")
                .raw(k.as_bytes())
                .raw(b"=\"")
                .raw(v.as_bytes())
                .raw(b"\"");
        }
        self
    }

    /// `<?xml version="1.0" encoding="utf-8"?>`.
    pub fn declaration(&mut self) -> &mut Self {
        self.raw(b"<?xml version=\"1.0\" encoding=\"utf-8\"?>\n")
    }

    /// Opens an element on its own line; its children go one level deeper.
    pub fn open(&mut self, tag: &str, attrs: &[(&str, &str)]) -> &mut Self {
        self.indent().tag(tag, attrs).raw(b">\n");
        self.open.push((tag.to_string(), true));
        self.depth += 1;
        self
    }

    /// Opens an element whose children stay at its own level (some exporters write
    /// `<mesh>` that way).
    pub fn open_flat(&mut self, tag: &str, attrs: &[(&str, &str)]) -> &mut Self {
        self.indent().tag(tag, attrs).raw(b">\n");
        self.open.push((tag.to_string(), false));
        self
    }

    /// Closes the innermost open element.
    ///
    /// # Panics
    /// When no element is open.
    pub fn close(&mut self) -> &mut Self {
        let (tag, nested) = self.open.pop().expect("close without open");
        if nested {
            self.depth -= 1;
        }
        self.indent().raw(b"</").raw(tag.as_bytes()).raw(b">\n")
    }

    /// `<tag attrs>text</tag>` on one line; `text` is written as given (XML already).
    pub fn leaf(&mut self, tag: &str, attrs: &[(&str, &str)], text: &str) -> &mut Self {
        self.indent()
            .tag(tag, attrs)
            .raw(b">")
            .raw(text.as_bytes())
            .raw(b"</")
            .raw(tag.as_bytes())
            .raw(b">\n")
    }

    /// `<tag attrs/>` on one line.
    pub fn empty(&mut self, tag: &str, attrs: &[(&str, &str)]) -> &mut Self {
        self.indent().tag(tag, attrs).raw(b"/>\n")
    }

    /// A line of XML written as given, at the current indentation.
    pub fn line(&mut self, xml: &str) -> &mut Self {
        self.indent().raw(xml.as_bytes()).raw(b"\n")
    }

    /// Starts an element with text content: `<tag attrs>`; write the text with [`Xml::raw`],
    /// [`Xml::fixed4`], [`Xml::uint`] in any number of chunks, then [`Xml::end_text`].
    pub fn start_text(&mut self, tag: &str, attrs: &[(&str, &str)]) -> &mut Self {
        self.indent().tag(tag, attrs).raw(b">");
        self.open.push((tag.to_string(), false));
        self
    }

    /// Ends the element [`Xml::start_text`] started: `</tag>` and the end of the line.
    ///
    /// # Panics
    /// When no element is open.
    pub fn end_text(&mut self) -> &mut Self {
        let (tag, _) = self.open.pop().expect("end_text without start_text");
        self.raw(b"</").raw(tag.as_bytes()).raw(b">\n")
    }

    /// `v` with at most 4 decimals, trailing zeros removed ("-0" as "0"), without allocating.
    pub fn fixed4(&mut self, v: f64) -> &mut Self {
        let k = (v * 10_000.0).round() as i64;
        let mut buf = [0u8; 32];
        let mut at = buf.len();
        let neg = k < 0;
        let mut a = k.unsigned_abs();
        let mut frac = a % 10_000;
        a /= 10_000;
        let mut digits = 4;
        while digits > 0 && frac.is_multiple_of(10) {
            frac /= 10;
            digits -= 1;
        }
        if digits > 0 {
            for _ in 0..digits {
                at -= 1;
                buf[at] = b'0' + (frac % 10) as u8;
                frac /= 10;
            }
            at -= 1;
            buf[at] = b'.';
        }
        loop {
            at -= 1;
            buf[at] = b'0' + (a % 10) as u8;
            a /= 10;
            if a == 0 {
                break;
            }
        }
        if neg && k != 0 {
            at -= 1;
            buf[at] = b'-';
        }
        self.raw(&buf[at..])
    }

    /// An unsigned integer followed by a space, without allocating.
    pub fn uint(&mut self, mut v: u64) -> &mut Self {
        let mut buf = [0u8; 24];
        let mut at = buf.len() - 1;
        buf[at] = b' ';
        loop {
            at -= 1;
            buf[at] = b'0' + (v % 10) as u8;
            v /= 10;
            if v == 0 {
                break;
            }
        }
        self.raw(&buf[at..])
    }

    /// Bytes written so far.
    pub fn bytes(&self) -> u64 {
        self.bytes
    }

    /// The output and the number of bytes written, or the first error met.
    ///
    /// # Panics
    /// When elements are still open (a generator bug).
    pub fn finish(self) -> io::Result<(W, u64)> {
        if let Some(e) = self.error {
            return Err(e);
        }
        assert!(
            self.open.is_empty(),
            "unclosed elements: {:?}",
            self.open.iter().map(|(t, _)| t).collect::<Vec<_>>()
        );
        Ok((self.out, self.bytes))
    }
}

/// `<asset>`: contributor, dates, unit and up axis.
#[derive(Debug, Clone, Copy)]
pub struct Asset<'a> {
    pub author: Option<&'a str>,
    pub authoring_tool: Option<&'a str>,
    pub comments: Option<&'a str>,
    /// `<created>` and `<modified>`.
    pub date: Option<&'a str>,
    /// `<unit name meter>`.
    pub unit: (&'a str, f32),
    /// "X_UP", "Y_UP" or "Z_UP".
    pub up_axis: &'a str,
}

impl Asset<'static> {
    /// Metres, the given up axis, no contributor.
    pub fn metres(up_axis: &'static str) -> Asset<'static> {
        Asset {
            author: None,
            authoring_tool: None,
            comments: None,
            date: None,
            unit: ("meter", 1.0),
            up_axis,
        }
    }
}

/// One `<input>` of a primitive.
#[derive(Debug, Clone, Copy)]
pub struct Input<'a> {
    pub semantic: &'a str,
    /// Id of the source (without `#`).
    pub source: &'a str,
    pub offset: u32,
    pub set: Option<u32>,
}

impl<'a> Input<'a> {
    pub fn new(semantic: &'a str, source: &'a str, offset: u32) -> Input<'a> {
        Input {
            semantic,
            source,
            offset,
            set: None,
        }
    }

    pub fn set(self, set: u32) -> Input<'a> {
        Input {
            set: Some(set),
            ..self
        }
    }
}

/// A colour or a texture of an effect.
#[derive(Debug, Clone, Copy)]
pub enum Value<'a> {
    Color([f32; 4]),
    Float(f32),
    /// `<texture texture="{image}-sampler" texcoord="…"/>`: the sampler of an image declared
    /// with [`Effect::samplers`].
    Texture {
        image: &'a str,
        texcoord: &'a str,
    },
}

/// Where a normal map is declared (the cooker reads both).
#[derive(Debug, Clone, Copy)]
pub enum Bump<'a> {
    None,
    /// `<technique profile="FCOLLADA"><bump bumptype="NORMALMAP">` (ColladaMaya, ColladaMax).
    Fcollada {
        image: &'a str,
        texcoord: &'a str,
    },
    /// `<technique profile="OpenCOLLADA3dsMax"><bump>` (OpenCOLLADA for 3ds Max).
    OpenCollada {
        image: &'a str,
        texcoord: &'a str,
    },
}

/// A profile_COMMON effect: the shading model and its terms, each written when present, in
/// the schema's order.
#[derive(Debug, Clone)]
pub struct Effect<'a> {
    pub id: &'a str,
    /// "constant", "lambert", "phong" or "blinn".
    pub model: &'a str,
    /// Images that get a surface/sampler2D `newparam` pair (`{image}-surface`,
    /// `{image}-sampler`, as FCollada names them).
    pub samplers: Vec<&'a str>,
    pub emission: Option<Value<'a>>,
    pub ambient: Option<Value<'a>>,
    pub diffuse: Option<Value<'a>>,
    pub specular: Option<Value<'a>>,
    pub shininess: Option<f32>,
    pub reflective: Option<Value<'a>>,
    pub reflectivity: Option<f32>,
    /// `<transparent opaque="…">`.
    pub transparent: Option<(&'a str, Value<'a>)>,
    pub transparency: Option<f32>,
    pub bump: Bump<'a>,
}

impl<'a> Effect<'a> {
    /// An effect of `model` with no terms yet.
    pub fn new(id: &'a str, model: &'a str) -> Effect<'a> {
        Effect {
            id,
            model,
            samplers: Vec::new(),
            emission: None,
            ambient: None,
            diffuse: None,
            specular: None,
            shininess: None,
            reflective: None,
            reflectivity: None,
            transparent: None,
            transparency: None,
            bump: Bump::None,
        }
    }
}

/// A light's kind and parameters.
#[derive(Debug, Clone, Copy)]
pub enum LightKind {
    Ambient,
    Directional,
    /// Constant, linear, quadratic attenuation.
    Point([f32; 3]),
    /// Attenuation, falloff_angle (full cone, degrees), falloff_exponent.
    Spot([f32; 3], f32, f32),
}

/// A perspective camera's field of view.
#[derive(Debug, Clone, Copy)]
pub enum Fov {
    Y(f32),
    X(f32),
}

/// A perspective camera.
#[derive(Debug, Clone, Copy)]
pub struct Camera<'a> {
    pub id: &'a str,
    pub fov: Fov,
    pub aspect: Option<f32>,
    pub znear: f32,
    pub zfar: f32,
}

/// An `<instance_material>` of an `<instance_geometry>`.
#[derive(Debug, Clone, Copy)]
pub struct Binding<'a> {
    pub symbol: &'a str,
    /// Material id (without `#`).
    pub target: &'a str,
    /// A `<bind_vertex_input semantic="…" input_semantic="TEXCOORD" input_set="0"/>`.
    pub texcoord: Option<&'a str>,
}

/// A COLLADA document being written: call the methods in document order (asset first, then
/// libraries, the visual scene, the scene), then [`Document::finish`].
pub struct Document<W: Write> {
    pub xml: Xml<W>,
    pub floats: FloatStyle,
    /// Children of `<mesh>` at the mesh's own level (as the bundled assets are written).
    pub flat_mesh: bool,
}

impl Document<Vec<u8>> {
    /// A document written into memory.
    pub fn in_memory(floats: FloatStyle, asset: &Asset) -> Document<Vec<u8>> {
        Document::begin(Vec::new(), floats, asset)
    }

    /// Closes the document and returns its text.
    pub fn into_string(self) -> String {
        let (bytes, _) = self.finish().expect("writing to memory cannot fail");
        String::from_utf8(bytes).expect("the writer writes UTF-8")
    }
}

impl<W: Write> Document<W> {
    /// Writes the declaration, opens `<COLLADA>` and writes the asset.
    pub fn begin(out: W, floats: FloatStyle, asset: &Asset) -> Document<W> {
        let mut d = Document {
            xml: Xml::new(out),
            floats,
            flat_mesh: false,
        };
        d.xml.declaration().open(
            "COLLADA",
            &[
                ("xmlns", "http://www.collada.org/2005/11/COLLADASchema"),
                ("version", "1.4.1"),
            ],
        );
        d.asset(asset);
        d
    }

    fn f(&self, x: f32) -> String {
        self.floats.format(x)
    }

    fn list(&self, v: &[f32]) -> String {
        self.floats.list(v)
    }

    fn asset(&mut self, a: &Asset) {
        let x = &mut self.xml;
        x.open("asset", &[]);
        if a.author.is_some() || a.authoring_tool.is_some() || a.comments.is_some() {
            x.open("contributor", &[]);
            for (tag, text) in [
                ("author", a.author),
                ("authoring_tool", a.authoring_tool),
                ("comments", a.comments),
            ] {
                if let Some(t) = text {
                    x.leaf(tag, &[], t);
                }
            }
            x.close();
        }
        if let Some(date) = a.date {
            x.leaf("created", &[], date).leaf("modified", &[], date);
        }
        let meter = self.floats.format(a.unit.1);
        let x = &mut self.xml;
        x.empty("unit", &[("name", a.unit.0), ("meter", &meter)])
            .leaf("up_axis", &[], a.up_axis)
            .close();
    }

    /// Opens a library (`library_images`, `library_effects`, …); close it with
    /// [`Document::end`].
    pub fn library(&mut self, name: &str) -> &mut Self {
        self.xml.open(name, &[]);
        self
    }

    /// Closes the innermost open element (a library, a geometry's primitive, a node, …).
    pub fn end(&mut self) -> &mut Self {
        self.xml.close();
        self
    }

    /// An `<image>` of `library_images`.
    pub fn image(&mut self, id: &str, uri: &str) -> &mut Self {
        self.xml
            .open("image", &[("id", id), ("name", id)])
            .leaf("init_from", &[], uri)
            .close();
        self
    }

    fn value(&self, v: &Value) -> String {
        match v {
            Value::Color(c) => inline("color", &[], &self.list(c)),
            Value::Float(f) => inline("float", &[], &self.f(*f)),
            Value::Texture { image, texcoord } => inline(
                "texture",
                &[
                    ("texture", &format!("{image}-sampler")),
                    ("texcoord", texcoord),
                ],
                "",
            ),
        }
    }

    fn sampler_params(&mut self, image: &str) {
        let surface = format!("{image}-surface");
        let sampler = format!("{image}-sampler");
        self.xml
            .open("newparam", &[("sid", &surface)])
            .open("surface", &[("type", "2D")])
            .leaf("init_from", &[], image)
            .leaf("format", &[], "A8R8G8B8")
            .close()
            .close()
            .open("newparam", &[("sid", &sampler)])
            .open("sampler2D", &[])
            .leaf("source", &[], &surface)
            .leaf("wrap_s", &[], "WRAP")
            .leaf("wrap_t", &[], "WRAP")
            .leaf("minfilter", &[], "LINEAR_MIPMAP_LINEAR")
            .leaf("magfilter", &[], "LINEAR")
            .close()
            .close();
    }

    /// An `<effect>` of `library_effects` (id `{id}` as given).
    pub fn effect(&mut self, e: &Effect) -> &mut Self {
        self.xml
            .open("effect", &[("id", e.id)])
            .open("profile_COMMON", &[]);
        for image in &e.samplers {
            self.sampler_params(image);
        }
        self.xml
            .open("technique", &[("sid", "common")])
            .open(e.model, &[]);
        let terms = [
            ("emission", e.emission),
            ("ambient", e.ambient),
            ("diffuse", e.diffuse),
            ("specular", e.specular),
            ("shininess", e.shininess.map(Value::Float)),
            ("reflective", e.reflective),
            ("reflectivity", e.reflectivity.map(Value::Float)),
        ];
        for (tag, v) in terms.into_iter().filter_map(|(tag, v)| Some((tag, v?))) {
            let inner = self.value(&v);
            self.xml.leaf(tag, &[], &inner);
        }
        if let Some((opaque, v)) = e.transparent {
            let inner = self.value(&v);
            self.xml.leaf("transparent", &[("opaque", opaque)], &inner);
        }
        if let Some(t) = e.transparency {
            let inner = inline("float", &[], &self.f(t));
            self.xml.leaf("transparency", &[], &inner);
        }
        self.xml.close();
        let (profile, bumptype, image, texcoord) = match e.bump {
            Bump::None => ("", None, "", ""),
            Bump::Fcollada { image, texcoord } => ("FCOLLADA", Some("NORMALMAP"), image, texcoord),
            Bump::OpenCollada { image, texcoord } => ("OpenCOLLADA3dsMax", None, image, texcoord),
        };
        if !profile.is_empty() {
            let bump_attrs: Vec<(&str, &str)> =
                bumptype.map(|b| ("bumptype", b)).into_iter().collect();
            let sampler = format!("{image}-sampler");
            self.xml
                .open("extra", &[])
                .open("technique", &[("profile", profile)])
                .open("bump", &bump_attrs)
                .empty("texture", &[("texture", &sampler), ("texcoord", texcoord)])
                .close()
                .close()
                .close();
        }
        self.xml.close().close().close();
        self
    }

    /// A `<material>` of `library_materials` instancing effect `effect`.
    pub fn material(&mut self, id: &str, effect: &str) -> &mut Self {
        self.xml
            .open("material", &[("id", id), ("name", id)])
            .empty("instance_effect", &[("url", &format!("#{effect}"))])
            .close();
        self
    }

    /// Opens `<geometry id name><mesh>`; end it with [`Document::end_geometry`].
    pub fn geometry(&mut self, id: &str, name: &str) -> &mut Self {
        self.xml.open("geometry", &[("id", id), ("name", name)]);
        if self.flat_mesh {
            self.xml.open_flat("mesh", &[]);
        } else {
            self.xml.open("mesh", &[]);
        }
        self
    }

    /// Closes `</mesh></geometry>`.
    pub fn end_geometry(&mut self) -> &mut Self {
        self.xml.close().close();
        self
    }

    /// A `<source>` of floats with an accessor over `params` (its stride).
    pub fn source(&mut self, id: &str, values: &[f32], params: &[&str]) -> &mut Self {
        let text = self.list(values);
        self.source_with(id, values.len(), params, |x| {
            x.raw(text.as_bytes());
        })
    }

    /// A `<source>` of `count` floats whose text `values` writes (in chunks, for large
    /// arrays), with an accessor over `params`.
    pub fn source_with(
        &mut self,
        id: &str,
        count: usize,
        params: &[&str],
        values: impl FnOnce(&mut Xml<W>),
    ) -> &mut Self {
        let array = format!("{id}-array");
        let stride = params.len().max(1);
        self.xml.open("source", &[("id", id)]).start_text(
            "float_array",
            &[("id", &array), ("count", &count.to_string())],
        );
        values(&mut self.xml);
        self.xml.end_text().open("technique_common", &[]).open(
            "accessor",
            &[
                ("source", &format!("#{array}")),
                ("count", &(count / stride).to_string()),
                ("stride", &stride.to_string()),
            ],
        );
        for p in params {
            self.xml.empty("param", &[("name", p), ("type", "float")]);
        }
        self.xml.close().close().close();
        self
    }

    /// `<vertices id>` with the POSITION input `positions`.
    pub fn vertices(&mut self, id: &str, positions: &str) -> &mut Self {
        self.xml
            .open("vertices", &[("id", id)])
            .empty(
                "input",
                &[
                    ("semantic", "POSITION"),
                    ("source", &format!("#{positions}")),
                ],
            )
            .close();
        self
    }

    /// Opens a primitive element (`polylist`, `triangles`, `polygons`, …) of `count`
    /// primitives with its inputs; write `<vcount>` and `<p>` ([`Document::indices`] or
    /// [`Xml::start_text`]), then [`Document::end`].
    pub fn primitive(
        &mut self,
        element: &str,
        material: &str,
        count: usize,
        inputs: &[Input],
    ) -> &mut Self {
        self.xml.open(
            element,
            &[("material", material), ("count", &count.to_string())],
        );
        for i in inputs {
            let source = format!("#{}", i.source);
            let offset = i.offset.to_string();
            let set = i.set.map(|s| s.to_string());
            let mut attrs = vec![
                ("semantic", i.semantic),
                ("source", source.as_str()),
                ("offset", offset.as_str()),
            ];
            if let Some(s) = &set {
                attrs.push(("set", s.as_str()));
            }
            self.xml.empty("input", &attrs);
        }
        self
    }

    /// `<tag>i j k …</tag>` (a `<vcount>` or a `<p>`).
    pub fn indices<T: std::fmt::Display>(
        &mut self,
        tag: &str,
        values: impl IntoIterator<Item = T>,
    ) -> &mut Self {
        self.xml.leaf(tag, &[], &int_list(values));
        self
    }

    /// A `<light>` of `library_lights`.
    pub fn light(&mut self, id: &str, kind: LightKind, color: [f32; 3]) -> &mut Self {
        let color = self.list(&color);
        let (tag, attenuation, cone) = match kind {
            LightKind::Ambient => ("ambient", None, None),
            LightKind::Directional => ("directional", None, None),
            LightKind::Point(a) => ("point", Some(a), None),
            LightKind::Spot(a, angle, exponent) => ("spot", Some(a), Some((angle, exponent))),
        };
        self.xml
            .open("light", &[("id", id), ("name", id)])
            .open("technique_common", &[])
            .open(tag, &[])
            .leaf("color", &[], &color);
        if let Some([c, l, q]) = attenuation {
            let (c, l, q) = (self.f(c), self.f(l), self.f(q));
            self.xml
                .leaf("constant_attenuation", &[], &c)
                .leaf("linear_attenuation", &[], &l)
                .leaf("quadratic_attenuation", &[], &q);
        }
        if let Some((angle, exponent)) = cone {
            let (a, e) = (self.f(angle), self.f(exponent));
            self.xml
                .leaf("falloff_angle", &[], &a)
                .leaf("falloff_exponent", &[], &e);
        }
        self.xml.close().close().close();
        self
    }

    /// A perspective `<camera>` of `library_cameras`.
    pub fn camera(&mut self, c: &Camera) -> &mut Self {
        let (fov_tag, fov) = match c.fov {
            Fov::Y(v) => ("yfov", v),
            Fov::X(v) => ("xfov", v),
        };
        let fov = self.f(fov);
        let aspect = c.aspect.map(|a| self.f(a));
        let (znear, zfar) = (self.f(c.znear), self.f(c.zfar));
        self.xml
            .open("camera", &[("id", c.id), ("name", c.id)])
            .open("optics", &[])
            .open("technique_common", &[])
            .open("perspective", &[])
            .leaf(fov_tag, &[], &fov);
        if let Some(a) = aspect {
            self.xml.leaf("aspect_ratio", &[], &a);
        }
        self.xml
            .leaf("znear", &[], &znear)
            .leaf("zfar", &[], &zfar)
            .close()
            .close()
            .close()
            .close();
        self
    }

    /// An `<animation>` of `library_animations`: a LINEAR sampler of one float output named
    /// `param`, its channel targeting `target` (`node/sid.ANGLE`, `node/sid.Z`).
    pub fn animation(
        &mut self,
        id: &str,
        target: &str,
        param: &str,
        times: &[f32],
        values: &[f32],
    ) -> &mut Self {
        let n = times.len();
        let (times, values) = (self.list(times), self.list(values));
        let interpolation = vec!["LINEAR"; n].join(" ");
        self.xml.open("animation", &[("id", id)]);
        for (suffix, array, text, name, ty) in [
            ("input", "float_array", &times, "TIME", "float"),
            ("output", "float_array", &values, param, "float"),
            (
                "interpolation",
                "Name_array",
                &interpolation,
                "INTERPOLATION",
                "name",
            ),
        ] {
            let source = format!("{id}-{suffix}");
            let array_id = format!("{source}-array");
            self.xml
                .open("source", &[("id", &source)])
                .leaf(array, &[("id", &array_id), ("count", &n.to_string())], text)
                .open("technique_common", &[])
                .open(
                    "accessor",
                    &[
                        ("source", &format!("#{array_id}")),
                        ("count", &n.to_string()),
                        ("stride", "1"),
                    ],
                )
                .empty("param", &[("name", name), ("type", ty)])
                .close()
                .close()
                .close();
        }
        let sampler = format!("{id}-sampler");
        self.xml.open("sampler", &[("id", &sampler)]);
        for (semantic, suffix) in [
            ("INPUT", "input"),
            ("OUTPUT", "output"),
            ("INTERPOLATION", "interpolation"),
        ] {
            self.xml.empty(
                "input",
                &[
                    ("semantic", semantic),
                    ("source", &format!("#{id}-{suffix}")),
                ],
            );
        }
        self.xml
            .close()
            .empty(
                "channel",
                &[("source", &format!("#{sampler}")), ("target", target)],
            )
            .close();
        self
    }

    /// Opens `library_visual_scenes` and a `<visual_scene>`; end both with
    /// [`Document::end_visual_scene`].
    pub fn visual_scene(&mut self, id: &str) -> &mut Self {
        self.xml
            .open("library_visual_scenes", &[])
            .open("visual_scene", &[("id", id), ("name", id)]);
        self
    }

    /// Closes the visual scene and its library.
    pub fn end_visual_scene(&mut self) -> &mut Self {
        self.xml.close().close();
        self
    }

    /// Opens `<node id name type="NODE">`; transforms, instances and child nodes follow, then
    /// [`Document::end`].
    pub fn node(&mut self, id: &str) -> &mut Self {
        self.xml
            .open("node", &[("id", id), ("name", id), ("type", "NODE")]);
        self
    }

    fn transform(&mut self, tag: &str, sid: Option<&str>, text: &str) -> &mut Self {
        let attrs: Vec<(&str, &str)> = sid.map(|s| ("sid", s)).into_iter().collect();
        self.xml.leaf(tag, &attrs, text);
        self
    }

    pub fn translate(&mut self, sid: Option<&str>, t: [f32; 3]) -> &mut Self {
        let text = self.list(&t);
        self.transform("translate", sid, &text)
    }

    /// `<rotate>` about `axis` by `degrees`.
    pub fn rotate(&mut self, sid: Option<&str>, axis: [f32; 3], degrees: f32) -> &mut Self {
        let text = self.list(&[axis[0], axis[1], axis[2], degrees]);
        self.transform("rotate", sid, &text)
    }

    pub fn scale(&mut self, sid: Option<&str>, s: [f32; 3]) -> &mut Self {
        let text = self.list(&s);
        self.transform("scale", sid, &text)
    }

    /// `<lookat>eye  target  up</lookat>` (groups separated by two spaces, as exporters do).
    pub fn lookat(
        &mut self,
        sid: Option<&str>,
        eye: [f32; 3],
        target: [f32; 3],
        up: [f32; 3],
    ) -> &mut Self {
        let text = format!(
            "{}  {}  {}",
            self.list(&eye),
            self.list(&target),
            self.list(&up)
        );
        self.transform("lookat", sid, &text)
    }

    /// `<instance_geometry>` with one `<instance_material>` per binding (none: no
    /// `<bind_material>`).
    pub fn instance_geometry(&mut self, url: &str, bindings: &[Binding]) -> &mut Self {
        if bindings.is_empty() {
            self.xml
                .empty("instance_geometry", &[("url", &format!("#{url}"))]);
            return self;
        }
        self.xml
            .open("instance_geometry", &[("url", &format!("#{url}"))])
            .open("bind_material", &[])
            .open("technique_common", &[]);
        for b in bindings {
            let target = format!("#{}", b.target);
            let attrs = [("symbol", b.symbol), ("target", target.as_str())];
            match b.texcoord {
                Some(semantic) => {
                    self.xml
                        .open("instance_material", &attrs)
                        .empty(
                            "bind_vertex_input",
                            &[
                                ("semantic", semantic),
                                ("input_semantic", "TEXCOORD"),
                                ("input_set", "0"),
                            ],
                        )
                        .close();
                }
                None => {
                    self.xml.empty("instance_material", &attrs);
                }
            }
        }
        self.xml.close().close().close();
        self
    }

    pub fn instance_light(&mut self, url: &str) -> &mut Self {
        self.xml
            .empty("instance_light", &[("url", &format!("#{url}"))]);
        self
    }

    pub fn instance_camera(&mut self, url: &str) -> &mut Self {
        self.xml
            .empty("instance_camera", &[("url", &format!("#{url}"))]);
        self
    }

    /// `<scene><instance_visual_scene url/></scene>`.
    pub fn scene(&mut self, visual_scene: &str) -> &mut Self {
        self.xml
            .open("scene", &[])
            .empty(
                "instance_visual_scene",
                &[("url", &format!("#{visual_scene}"))],
            )
            .close();
        self
    }

    /// Closes `</COLLADA>` and returns the output and its length in bytes (or the first
    /// error).
    pub fn finish(mut self) -> io::Result<(W, u64)> {
        self.xml.close();
        self.xml.finish()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exporter_floats() {
        assert_eq!(exporter_float(1.777778), "1.777778");
        assert_eq!(exporter_float(-0.0000001), "0");
        assert_eq!(exporter_float(-2.6), "-2.6");
        assert_eq!(exporter_float(40.0), "40");
    }

    #[test]
    fn fixed4_and_uint() {
        let mut x = Xml::new(Vec::new());
        x.fixed4(-0.00004)
            .raw(b" ")
            .fixed4(-1.25)
            .raw(b" ")
            .fixed4(3.0);
        x.raw(b" ").uint(1203);
        assert_eq!(x.finish().unwrap().0, b"0 -1.25 3 1203 ");
    }

    #[test]
    fn a_minimal_document() {
        let mut d = Document::in_memory(FloatStyle::Exact, &Asset::metres("Y_UP"));
        d.visual_scene("s")
            .node("n")
            .translate(None, [1.0, 0.5, 0.0]);
        d.end().end_visual_scene().scene("s");
        assert_eq!(
            d.into_string(),
            r##"<?xml version="1.0" encoding="utf-8"?>
<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">
  <asset>
    <unit name="meter" meter="1"/>
    <up_axis>Y_UP</up_axis>
  </asset>
  <library_visual_scenes>
    <visual_scene id="s" name="s">
      <node id="n" name="n" type="NODE">
        <translate>1 0.5 0</translate>
      </node>
    </visual_scene>
  </library_visual_scenes>
  <scene>
    <instance_visual_scene url="#s"/>
  </scene>
</COLLADA>
"##
        );
    }
}
