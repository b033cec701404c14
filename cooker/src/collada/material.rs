//! Lowering, materials: `<library_materials>`, the profile_COMMON effects they instantiate,
//! and the `<image>`s their textures use.
//!
//! # Materials
//!
//! Every `<material>` with an id becomes one [`Material`] with that id, in document order, so
//! that `<instance_material target>` can bind it. Its `<instance_effect url>` names the effect:
//! a url that names nothing is an error (a truly broken reference); an effect without
//! profile_COMMON (only GLSL or CG), a material without `<instance_effect>` or a url into
//! another document give [`Material::fallback`] under the material's id, with a warning. An
//! effect that several materials instantiate is lowered once.
//!
//! # Effects (docs/SHADING.md's table)
//!
//! | technique | diffuse | specular, shininess | emission |
//! |---|---|---|---|
//! | `<constant>` | black | black, 0 | `<emission>` |
//! | `<lambert>` | `<diffuse>` | black, 0 | `<emission>` |
//! | `<phong>`, `<blinn>` | `<diffuse>` | `<specular>`, `<shininess>` | `<emission>` |
//!
//! A slot absent from the file is black. A slot is `<color>` (3 or 4 numbers; NaN and infinity
//! become 0, colour is clamped to [0, 65504] and alpha to [0, 1]), `<param ref>` naming a
//! `<newparam>` that holds a `<float3>`/`<float4>`, or `<texture texture="…">`, whose colour is
//! then white. `<shininess>` is `<float>` or `<param ref>` to a `<newparam><float>`; it defaults
//! to [`DEFAULT_SHININESS`] for phong and blinn and is clamped to [0, 10⁴].
//!
//! # Textures
//!
//! The `texture` attribute is resolved, in this order:
//! 1. a `<newparam sid>` of the effect (profile scope wins over effect scope) holding
//!    - a `<sampler2D>` whose `<source>` names a `<newparam>` holding a `<surface>` whose
//!      `<init_from>` is an image id (COLLADA 1.4), or names an image id itself (sloppy 1.4);
//!    - a `<sampler2D>` with `<instance_image url>` (COLLADA 1.5);
//!    - a `<surface>` directly (sloppy);
//! 2. an `<image>` id directly (COLLADA 1.5 and many 1.4 exporters).
//!
//! Anything that does not end at an `<image>` is a warning and the slot keeps its default colour
//! (grey 0.6 for diffuse, black otherwise), with no texture. An image's URI is `<init_from>uri`
//! (1.4) or `<init_from><ref>uri` (1.5), wherever the `<image>` is declared
//! (`<library_images>`, an effect, a profile, a 1.5 `<newparam>`); embedded image data is not
//! supported (warning, no texture). Only images that some material uses become [`Image`]s, each
//! once, in order of first use. Whether the file exists is the textures stage's business.
//!
//! # Normal maps and double-sidedness
//!
//! A `<bump>` inside an `<extra>` of the effect, in a `<technique profile>` of FCOLLADA, MAX3D,
//! OpenCOLLADA, OpenCOLLADA3dsMax, OpenCOLLADAMaya or MAYA (or directly in the `<extra>`, as some
//! OpenCOLLADA files have it), whose `<texture>` resolves as above, is the normal map. A
//! `bumptype="HEIGHTFIELD"` map is used as a normal map too, with a warning. A `<double_sided>`
//! of `1` or `true` in any `<extra>` of the effect makes the material double-sided.
//!
//! # Transparency
//!
//! `<transparent opaque="…">` (colour or texture) and `<transparency>` (default 1) give one
//! opacity by the COLLADA 1.4/1.5 rules, where a = the transparent colour's alpha, lum = its
//! Rec. 709 luminance and t = transparency:
//!
//! | opaque | opacity |
//! |---|---|
//! | `A_ONE` (default) | a·t |
//! | `A_ZERO` | 1 − a·t |
//! | `RGB_ZERO` | 1 − lum·t |
//! | `RGB_ONE` | lum·t |
//!
//! Our rules on top of the specification, see [`opacity`]:
//! - Without `<transparent>` the transparent colour is white, alpha 1 (so `<transparency>`
//!   alone still counts, as most importers read it).
//! - A texture in `<transparent>` cannot be represented (the pack has one opacity per material):
//!   its texels are taken as fully opaque for the mode (a = 1 for `A_ONE`, rgb = 0 for
//!   `RGB_ZERO`…), with a warning.
//! - A result of (nearly) 0, a material that would be invisible, is what exporters write for
//!   opaque materials (Max and Blender exporters write `transparency` 0 with `A_ONE` and a white
//!   colour, meaning "0 % transparent"): such a material is cooked opaque, with a warning.
//!   Nobody exports an invisible material on purpose.

use super::dom::{child, children, tag, Ctx};
use super::floats::parse_number;
use super::uri;
use crate::error::Result;
use crate::scene::{Image, Material, Slot, TextureRef};
use roxmltree::{Node, NodeId};
use shadelab_format::ShadingModel;
use std::collections::HashMap;

/// Shininess of a phong or blinn effect without `<shininess>`.
pub const DEFAULT_SHININESS: f32 = 20.0;
/// An opacity at or below this is "invisible", read as an exporter's way of saying opaque.
pub const INVISIBLE: f32 = 1e-3;
/// `<extra>` profiles whose `<bump>` is read as a normal map.
pub const BUMP_PROFILES: [&str; 6] = [
    "FCOLLADA",
    "MAX3D",
    "OpenCOLLADA",
    "OpenCOLLADA3dsMax",
    "OpenCOLLADAMaya",
    "MAYA",
];

/// Lowers `<library_materials>` and the effects and images they use.
pub fn lower(ctx: &Ctx) -> Result<(Vec<Image>, Vec<Material>)> {
    let mut lowering = Lowering {
        ctx,
        images: Vec::new(),
        image_index: HashMap::new(),
        effects: HashMap::new(),
    };
    let root = ctx.doc.root_element();
    let mut materials = Vec::new();
    for m in children(root, "library_materials").flat_map(|l| children(l, "material")) {
        let Some(id) = m.attribute("id") else {
            ctx.warn(m, "material without id (nothing can bind it): skipped");
            continue;
        };
        materials.push(lowering.material(m, id)?);
    }
    Ok((lowering.images, materials))
}

struct Lowering<'c, 'a, 'i> {
    ctx: &'c Ctx<'a, 'i>,
    images: Vec<Image>,
    /// `<image>` element → index into `images`.
    image_index: HashMap<NodeId, usize>,
    /// `<effect>` element → its lowering, for effects that several materials instantiate.
    effects: HashMap<NodeId, Material>,
}

/// The `<newparam>`s in scope of an effect's technique, by sid.
type Params<'a, 'i> = HashMap<&'a str, Node<'a, 'i>>;

/// Which slot a colour or texture fills (for its default colour).
#[derive(Clone, Copy, PartialEq)]
enum SlotKind {
    Diffuse,
    Other,
}

impl<'a, 'i> Lowering<'_, 'a, 'i> {
    fn material(&mut self, m: Node<'a, 'i>, id: &str) -> Result<Material> {
        let ctx = self.ctx;
        let fallback = || Material {
            id: id.to_string(),
            ..Material::fallback()
        };
        let Some(inst) = child(m, "instance_effect") else {
            ctx.warn(m, "material without <instance_effect>: default material");
            return Ok(fallback());
        };
        let url = ctx.attr(inst, "url")?;
        if ctx.external(url) {
            ctx.warn(
                inst,
                format!(
                    "effect \"{url}\" is in another document (not supported): default material"
                ),
            );
            return Ok(fallback());
        }
        let effect = ctx.lookup(inst, url)?;
        if tag(&effect) != "effect" {
            return Err(ctx.err(
                inst,
                format!("url \"{url}\" names a <{}>, not an <effect>", tag(&effect)),
            ));
        }
        let lowered = match self.effects.get(&effect.id()) {
            Some(known) => known.clone(),
            None => {
                let lowered = self.effect(effect)?;
                self.effects.insert(effect.id(), lowered.clone());
                lowered
            }
        };
        Ok(Material {
            id: id.to_string(),
            ..lowered
        })
    }

    /// The material an `<effect>` describes (its id is the caller's to set).
    fn effect(&mut self, effect: Node<'a, 'i>) -> Result<Material> {
        let ctx = self.ctx;
        let fallback = Material::fallback;
        let Some(profile) = child(effect, "profile_COMMON") else {
            ctx.warn(effect, "effect has no <profile_COMMON> (only shader profiles are not supported): default material");
            return Ok(fallback());
        };
        let Some((shading, model)) = shading_of(profile) else {
            ctx.warn(profile, "profile_COMMON has no constant, lambert, phong or blinn technique: default material");
            return Ok(fallback());
        };
        let mut params = Params::new();
        for scope in [effect, profile] {
            for p in children(scope, "newparam") {
                if let Some(sid) = p.attribute("sid") {
                    params.insert(sid, p);
                }
            }
        }
        let emission = self.slot(shading, "emission", &params, SlotKind::Other)?;
        let (mut diffuse, mut specular, mut shininess) = (Slot::BLACK, Slot::BLACK, 0.0);
        if model != ShadingModel::Constant {
            diffuse = self.slot(shading, "diffuse", &params, SlotKind::Diffuse)?;
        }
        if matches!(model, ShadingModel::Phong | ShadingModel::Blinn) {
            specular = self.slot(shading, "specular", &params, SlotKind::Other)?;
            shininess = match self.float(shading, "shininess", &params)? {
                Some(s) if s.is_finite() => s.clamp(0.0, 1e4),
                Some(s) => {
                    ctx.warn(
                        shading,
                        format!("shininess {s} is not finite: {DEFAULT_SHININESS}"),
                    );
                    DEFAULT_SHININESS
                }
                None => DEFAULT_SHININESS,
            };
        }
        let opacity = self.opacity(shading, &params)?;
        let normal_map = self.normal_map(effect, &params);
        let double_sided = effect
            .descendants()
            .filter(|d| tag(d) == "double_sided" && d.ancestors().any(|a| tag(&a) == "extra"))
            .any(|d| {
                matches!(
                    d.text().unwrap_or("").trim(),
                    "1" | "true" | "TRUE" | "True"
                )
            });
        Ok(Material {
            id: String::new(),
            model,
            emission,
            diffuse,
            specular,
            shininess,
            normal_map,
            opacity,
            double_sided,
        })
    }

    /// A colour-or-texture slot.
    fn slot(
        &mut self,
        shading: Node<'a, 'i>,
        name: &str,
        params: &Params<'a, 'i>,
        kind: SlotKind,
    ) -> Result<Slot> {
        let ctx = self.ctx;
        let default = match kind {
            SlotKind::Diffuse => Slot {
                color: [0.6, 0.6, 0.6, 1.0],
                texture: None,
            },
            SlotKind::Other => Slot::BLACK,
        };
        let Some(e) = child(shading, name).and_then(|s| s.children().find(|c| c.is_element()))
        else {
            return Ok(Slot::BLACK);
        };
        match tag(&e) {
            "color" => Ok(Slot {
                color: self.color(e)?,
                texture: None,
            }),
            "param" => match self.param(e, params) {
                Some(p) => match ["float4", "float3"].iter().find_map(|t| child(p, t)) {
                    Some(value) => Ok(Slot {
                        color: self.color(value)?,
                        texture: None,
                    }),
                    None => {
                        ctx.warn(
                            e,
                            "param names a newparam without float3 or float4: default colour",
                        );
                        Ok(default)
                    }
                },
                None => Ok(default),
            },
            "texture" => match self.texture(e, params) {
                Some(t) => Ok(Slot {
                    color: [1.0; 4],
                    texture: Some(t),
                }),
                None => Ok(default),
            },
            other => {
                ctx.warn(
                    e,
                    format!("<{other}> in <{name}> is not a colour or a texture: default colour"),
                );
                Ok(default)
            }
        }
    }

    /// An RGB or RGBA colour, cleaned: finite, colour in [0, 65504], alpha in [0, 1].
    fn color(&self, e: Node) -> Result<[f32; 4]> {
        let v = self.ctx.floats(e)?;
        if v.len() != 3 && v.len() != 4 {
            return Err(self
                .ctx
                .err(e, format!("expected 3 or 4 numbers, found {}", v.len())));
        }
        let mut rgb = [v[0], v[1], v[2]];
        self.ctx.clean_channels(e, "colour", &mut rgb, 65504.0);
        let mut alpha = [v.get(3).copied().unwrap_or(1.0)];
        self.ctx.clean_channels(e, "alpha", &mut alpha, 1.0);
        Ok([rgb[0], rgb[1], rgb[2], alpha[0]])
    }

    /// The `<newparam>` a `<param ref>` names, or None with a warning.
    fn param(&self, e: Node<'a, 'i>, params: &Params<'a, 'i>) -> Option<Node<'a, 'i>> {
        let name = e.attribute("ref").unwrap_or("");
        let found = params.get(name).copied();
        if found.is_none() {
            self.ctx.warn(
                e,
                format!("param ref \"{name}\" names no newparam of the effect: default value"),
            );
        }
        found
    }

    /// A `<float>` or `<param ref>` scalar slot; None when absent.
    fn float(
        &self,
        shading: Node<'a, 'i>,
        name: &str,
        params: &Params<'a, 'i>,
    ) -> Result<Option<f32>> {
        let Some(e) = child(shading, name).and_then(|s| s.children().find(|c| c.is_element()))
        else {
            return Ok(None);
        };
        let value = match tag(&e) {
            "float" => Some(e),
            "param" => self.param(e, params).and_then(|p| child(p, "float")),
            _ => None,
        };
        let Some(value) = value else {
            self.ctx.warn(
                e,
                format!("<{name}> holds neither a <float> nor a param to one: ignored"),
            );
            return Ok(None);
        };
        let text = value.text().unwrap_or("").trim();
        match parse_number(text) {
            Some(v) => Ok(Some(v)),
            None => Err(self.ctx.err(value, format!("\"{text}\" is not a number"))),
        }
    }

    fn opacity(&mut self, shading: Node<'a, 'i>, params: &Params<'a, 'i>) -> Result<f32> {
        let ctx = self.ctx;
        let transparency = match self.float(shading, "transparency", params)? {
            Some(t) if t.is_finite() => t,
            Some(t) => {
                ctx.warn(shading, format!("transparency {t} is not finite: 1"));
                1.0
            }
            None => 1.0,
        };
        let transparent = child(shading, "transparent");
        let mode = match transparent.and_then(|t| t.attribute("opaque")) {
            None => Opaque::AOne,
            Some(name) => Opaque::parse(name).unwrap_or_else(|| {
                ctx.warn(shading, format!("unknown opaque mode \"{name}\": A_ONE"));
                Opaque::AOne
            }),
        };
        let value = transparent.and_then(|t| t.children().find(|c| c.is_element()));
        let color = match value {
            None => TransparentColor::Absent,
            Some(e) if tag(&e) == "color" => TransparentColor::Color(self.color(e)?),
            Some(e) if tag(&e) == "texture" => {
                ctx.warn(
                    e,
                    "transparency textures are not supported: the texture is taken as fully opaque",
                );
                TransparentColor::Texture
            }
            Some(e) if tag(&e) == "param" => {
                match self.param(e, params).and_then(|p| child(p, "float4")) {
                    Some(v) => TransparentColor::Color(self.color(v)?),
                    None => TransparentColor::Absent,
                }
            }
            Some(e) => {
                ctx.warn(
                    e,
                    format!(
                        "<{}> in <transparent> is not a colour or a texture: ignored",
                        tag(&e)
                    ),
                );
                TransparentColor::Absent
            }
        };
        let by_rules = opacity_by_rules(mode, color, transparency);
        if by_rules <= INVISIBLE {
            ctx.warn(
                shading,
                format!(
                    "fully transparent by the COLLADA rules ({} with transparency {transparency}), which exporters \
                     write for opaque materials: cooked opaque",
                    mode.name()
                ),
            );
        }
        Ok(opacity(mode, color, transparency))
    }

    /// The normal map of an effect's `<bump>` extras (see the module doc).
    fn normal_map(&mut self, effect: Node<'a, 'i>, params: &Params<'a, 'i>) -> Option<TextureRef> {
        for (bump, texture) in bump_textures(effect) {
            if bump
                .attribute("bumptype")
                .is_some_and(|t| t.eq_ignore_ascii_case("HEIGHTFIELD"))
            {
                self.ctx.warn(
                    bump,
                    "height-field bump map: used as a tangent-space normal map",
                );
            }
            if let Some(t) = self.texture(texture, params) {
                return Some(t);
            }
        }
        None
    }

    /// Resolves a `<texture texture="…">` to an image (see the module doc), or None with a
    /// warning.
    fn texture(&mut self, e: Node<'a, 'i>, params: &Params<'a, 'i>) -> Option<TextureRef> {
        let ctx = self.ctx;
        let Some(name) = e.attribute("texture") else {
            ctx.warn(e, "texture without a texture attribute: no texture");
            return None;
        };
        let image = self.image_of(name, params);
        match image {
            Some(img) => self.image(img),
            None => {
                ctx.warn(e, format!("texture \"{name}\" leads to no <image> (through newparams or as an id): no texture"));
                None
            }
        }
    }

    fn image_of(&self, name: &str, params: &Params<'a, 'i>) -> Option<Node<'a, 'i>> {
        let by_id = |id: &str| self.ctx.element(id).filter(|n| tag(n) == "image");
        let surface_image = |surface: Node<'a, 'i>| {
            child(surface, "init_from").and_then(|i| by_id(i.text().unwrap_or("")))
        };
        let Some(param) = params.get(name) else {
            return by_id(name);
        };
        if let Some(sampler) = child(*param, "sampler2D") {
            if let Some(inst) = child(sampler, "instance_image") {
                return by_id(inst.attribute("url").unwrap_or(""));
            }
            let source = child(sampler, "source")?.text().unwrap_or("").trim();
            return match params.get(source).and_then(|p| child(*p, "surface")) {
                Some(surface) => surface_image(surface),
                None => by_id(source),
            };
        }
        if let Some(surface) = child(*param, "surface") {
            return surface_image(surface);
        }
        by_id(name)
    }

    /// The [`TextureRef`] of an `<image>` element, adding it to the images on first use.
    fn image(&mut self, img: Node<'a, 'i>) -> Option<TextureRef> {
        if let Some(&i) = self.image_index.get(&img.id()) {
            return Some(TextureRef { image: i });
        }
        let ctx = self.ctx;
        let init = child(img, "init_from");
        let uri = init.and_then(|i| match child(i, "ref") {
            Some(r) => r.text(),
            None => i.text(),
        });
        let uri = uri.map(str::trim).filter(|u| !u.is_empty());
        let Some(uri) = uri else {
            ctx.warn(img, "image without an <init_from> URI (embedded image data is not supported): no texture");
            return None;
        };
        let index = self.images.len();
        self.images.push(Image {
            id: img.attribute("id").unwrap_or("").to_string(),
            uri: uri.to_string(),
            path: uri::resolve(ctx.file, uri),
        });
        self.image_index.insert(img.id(), index);
        Some(TextureRef { image: index })
    }
}

/// The profile_COMMON shading element (`<constant>`, `<lambert>`, `<phong>`, `<blinn>`) of the
/// first technique that has one.
fn shading_of<'a, 'i>(profile: Node<'a, 'i>) -> Option<(Node<'a, 'i>, ShadingModel)> {
    let models = [
        ("constant", ShadingModel::Constant),
        ("lambert", ShadingModel::Lambert),
        ("phong", ShadingModel::Phong),
        ("blinn", ShadingModel::Blinn),
    ];
    children(profile, "technique").find_map(|t| {
        t.children().filter(|c| c.is_element()).find_map(|c| {
            models
                .iter()
                .find(|(name, _)| *name == tag(&c))
                .map(|(_, model)| (c, *model))
        })
    })
}

/// The `<bump>` elements of an effect that can be its normal map (inside an `<extra>`, in a
/// technique of one of the [`BUMP_PROFILES`] or of none), each with its `<texture>`.
fn bump_textures<'a, 'i>(
    effect: Node<'a, 'i>,
) -> impl Iterator<Item = (Node<'a, 'i>, Node<'a, 'i>)> {
    effect
        .descendants()
        .filter(|d| tag(d) == "bump")
        .filter(move |bump| {
            let mut in_extra = false;
            let mut profile_ok = true;
            for a in bump
                .ancestors()
                .skip(1)
                .take_while(|a| a.id() != effect.id())
            {
                match tag(&a) {
                    "extra" => {
                        in_extra = true;
                        break;
                    }
                    "technique" => {
                        if let Some(p) = a.attribute("profile") {
                            profile_ok = BUMP_PROFILES.contains(&p);
                        }
                    }
                    _ => {}
                }
            }
            in_extra && profile_ok
        })
        .filter_map(|bump| child(bump, "texture").map(|t| (bump, t)))
}

/// The `texcoord` semantics of the textures a `<material>` uses, as the pack uses them, in the
/// order their claim on the mesh's one UV set goes: diffuse, specular, emission, normal map
/// (only the slots its shading model reads), each once. Empty when the material names no
/// effect, the effect has no profile_COMMON technique, or no texture has a `texcoord`. Quiet:
/// [`lower`] reports what is wrong with the material.
pub fn texcoords<'a>(ctx: &Ctx<'a, '_>, material: Node<'a, '_>) -> Vec<&'a str> {
    let mut out = Vec::new();
    let effect = child(material, "instance_effect")
        .and_then(|i| i.attribute("url"))
        .and_then(|url| ctx.element(url))
        .filter(|e| tag(e) == "effect");
    let Some(effect) = effect else {
        return out;
    };
    let Some((shading, model)) = child(effect, "profile_COMMON").and_then(shading_of) else {
        return out;
    };
    let slots: &[&str] = match model {
        ShadingModel::Constant => &["emission"],
        ShadingModel::Lambert => &["diffuse", "emission"],
        ShadingModel::Phong | ShadingModel::Blinn => &["diffuse", "specular", "emission"],
    };
    let textures = slots
        .iter()
        .filter_map(|name| {
            child(shading, name)
                .and_then(|s| s.children().find(|c| c.is_element()))
                .filter(|e| tag(e) == "texture")
        })
        .chain(bump_textures(effect).map(|(_, t)| t));
    for texture in textures {
        if let Some(semantic) = texture.attribute("texcoord").map(str::trim) {
            if !semantic.is_empty() && !out.contains(&semantic) {
                out.push(semantic);
            }
        }
    }
    out
}

/// The `opaque` attribute of `<transparent>`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Opaque {
    AOne,
    AZero,
    RgbZero,
    RgbOne,
}

impl Opaque {
    pub fn parse(name: &str) -> Option<Opaque> {
        Some(match name.trim() {
            "A_ONE" => Opaque::AOne,
            "A_ZERO" => Opaque::AZero,
            "RGB_ZERO" => Opaque::RgbZero,
            "RGB_ONE" => Opaque::RgbOne,
            _ => return None,
        })
    }

    fn name(self) -> &'static str {
        match self {
            Opaque::AOne => "A_ONE",
            Opaque::AZero => "A_ZERO",
            Opaque::RgbZero => "RGB_ZERO",
            Opaque::RgbOne => "RGB_ONE",
        }
    }
}

/// What `<transparent>` holds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TransparentColor {
    /// No `<transparent>` (read as white, alpha 1).
    Absent,
    Color([f32; 4]),
    /// A texture, taken as fully opaque texels for the mode.
    Texture,
}

/// The opacity by the COLLADA rules alone (the table in the module doc), in [0, 1].
pub fn opacity_by_rules(mode: Opaque, color: TransparentColor, transparency: f32) -> f32 {
    let [r, g, b, a] = match (color, mode) {
        (TransparentColor::Color(c), _) => c,
        (TransparentColor::Absent, _) => [1.0; 4],
        // Opaque texels for each mode.
        (TransparentColor::Texture, Opaque::AOne) => [1.0; 4],
        (TransparentColor::Texture, Opaque::AZero) => [0.0; 4],
        (TransparentColor::Texture, Opaque::RgbZero) => [0.0; 4],
        (TransparentColor::Texture, Opaque::RgbOne) => [1.0; 4],
    };
    let luminance = 0.212671 * r + 0.715160 * g + 0.072169 * b;
    let o = match mode {
        Opaque::AOne => a * transparency,
        Opaque::AZero => 1.0 - a * transparency,
        Opaque::RgbZero => 1.0 - luminance * transparency,
        Opaque::RgbOne => luminance * transparency,
    };
    if o.is_finite() {
        o.clamp(0.0, 1.0)
    } else {
        1.0
    }
}

/// The opacity the pack stores: [`opacity_by_rules`], except that an invisible result
/// (≤ [`INVISIBLE`]) is read as the exporter's "opaque" and gives 1.
pub fn opacity(mode: Opaque, color: TransparentColor, transparency: f32) -> f32 {
    let o = opacity_by_rules(mode, color, transparency);
    if o <= INVISIBLE {
        1.0
    } else {
        o
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    /// Lowers the materials of a document made of `body`; returns them with the warnings.
    fn lower_doc(body: &str) -> Result<(Vec<Image>, Vec<Material>, Vec<String>)> {
        let xml = format!(
            r##"<?xml version="1.0"?><COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1"><asset/>{body}</COLLADA>"##
        );
        let doc = roxmltree::Document::parse(&xml).unwrap();
        let ctx = Ctx::new(Path::new("/scenes/t.dae"), &doc)?;
        let (images, materials) = lower(&ctx)?;
        Ok((images, materials, ctx.warnings.into_inner().unwrap()))
    }

    /// One material `m` whose effect's profile_COMMON holds `profile` (newparams and a technique).
    fn one(profile: &str, extra: &str) -> (Vec<Image>, Material, Vec<String>) {
        let body = format!(
            r##"<library_images><image id="img"><init_from>tex/brick.png</init_from></image></library_images>
            <library_effects><effect id="fx"><profile_COMMON>{profile}</profile_COMMON>{extra}</effect></library_effects>
            <library_materials><material id="m"><instance_effect url="#fx"/></material></library_materials>"##
        );
        let (images, mut materials, warnings) = lower_doc(&body).unwrap();
        assert_eq!(materials.len(), 1);
        (images, materials.remove(0), warnings)
    }

    fn technique(model: &str, slots: &str) -> String {
        format!(r##"<technique sid="common"><{model}>{slots}</{model}></technique>"##)
    }

    const SLOTS: &str = r##"<emission><color>0.1 0.2 0.3 1</color></emission>
        <ambient><color>1 1 1 1</color></ambient>
        <diffuse><color>0.5 0.25 0.125 1</color></diffuse>
        <specular><color>0.9 0.8 0.7 1</color></specular>
        <shininess><float>32</float></shininess>"##;

    #[test]
    fn each_shading_model_follows_the_table() {
        let color = |c: [f32; 4]| Slot {
            color: c,
            texture: None,
        };
        let emission = color([0.1, 0.2, 0.3, 1.0]);
        let diffuse = color([0.5, 0.25, 0.125, 1.0]);
        let specular = color([0.9, 0.8, 0.7, 1.0]);
        for (name, model, d, s, shininess) in [
            (
                "constant",
                ShadingModel::Constant,
                Slot::BLACK,
                Slot::BLACK,
                0.0,
            ),
            ("lambert", ShadingModel::Lambert, diffuse, Slot::BLACK, 0.0),
            ("phong", ShadingModel::Phong, diffuse, specular, 32.0),
            ("blinn", ShadingModel::Blinn, diffuse, specular, 32.0),
        ] {
            let (images, m, warnings) = one(&technique(name, SLOTS), "");
            assert!(images.is_empty());
            assert_eq!(m.id, "m");
            assert_eq!(m.model, model, "{name}");
            assert_eq!(m.emission, emission, "{name}");
            assert_eq!(m.diffuse, d, "{name}");
            assert_eq!(m.specular, s, "{name}");
            assert_eq!(m.shininess, shininess, "{name}");
            assert_eq!(
                (m.opacity, m.normal_map, m.double_sided),
                (1.0, None, false)
            );
            assert!(warnings.is_empty(), "{warnings:?}");
        }
    }

    #[test]
    fn slots_as_param_refs_rgb_colours_and_defaults() {
        let profile = r##"<newparam sid="tint"><float4>0.25 0.5 0.75 1</float4></newparam>
            <newparam sid="gloss"><float>64</float></newparam>
            <technique sid="t"><phong><diffuse><param ref="tint"/></diffuse>
            <specular><color>1 1 1</color></specular><shininess><param ref="gloss"/></shininess></phong></technique>"##;
        let (_, m, warnings) = one(profile, "");
        assert_eq!(m.diffuse.color, [0.25, 0.5, 0.75, 1.0]);
        assert_eq!(m.specular.color, [1.0, 1.0, 1.0, 1.0]);
        assert_eq!(m.emission, Slot::BLACK);
        assert_eq!(m.shininess, 64.0);
        assert!(warnings.is_empty(), "{warnings:?}");

        // No shininess: the default; colours with NaN, negative and huge values are cleaned.
        // Each repair is counted in a warning (issue 10: nothing is repaired silently).
        let (_, m, warnings) = one(
            &technique("blinn", "<diffuse><color>NaN -1 1e9 2</color></diffuse>"),
            "",
        );
        assert_eq!(m.shininess, DEFAULT_SHININESS);
        assert_eq!(m.diffuse.color, [0.0, 0.0, 65504.0, 1.0]);
        assert_eq!(warnings.len(), 2, "{warnings:?}");
        assert!(
            warnings[0].ends_with(
                "diffuse/color: colour NaN -1 1000000000: 1 NaN or infinite set to 0, \
                 2 clamped to [0, 65504]"
            ),
            "{warnings:?}"
        );
        assert!(
            warnings[1].ends_with("alpha 2: 1 clamped to [0, 1]"),
            "{warnings:?}"
        );

        // Decimal commas (FBX COLLADA in some locales).
        let (_, m, _) = one(
            &technique(
                "lambert",
                "<diffuse><color>0,5 0,25 1,000000 1</color></diffuse>",
            ),
            "",
        );
        assert_eq!(m.diffuse.color, [0.5, 0.25, 1.0, 1.0]);
    }

    #[test]
    fn texture_through_the_newparam_chain_of_1_4() {
        let profile = r##"<newparam sid="surf"><surface type="2D"><init_from>img</init_from></surface></newparam>
            <newparam sid="samp"><sampler2D><source>surf</source></sampler2D></newparam>
            <technique sid="t"><lambert><diffuse><texture texture="samp" texcoord="UV0"/></diffuse>
            <emission><texture texture="samp" texcoord="UV0"/></emission></lambert></technique>"##;
        let (images, m, warnings) = one(profile, "");
        assert_eq!(images.len(), 1, "one image, used twice");
        assert_eq!(images[0].id, "img");
        assert_eq!(images[0].uri, "tex/brick.png");
        assert_eq!(
            images[0].path.as_deref(),
            Some(Path::new("/scenes/tex/brick.png"))
        );
        let textured = Slot {
            color: [1.0; 4],
            texture: Some(TextureRef { image: 0 }),
        };
        assert_eq!(m.diffuse, textured);
        assert_eq!(m.emission, textured);
        assert!(warnings.is_empty(), "{warnings:?}");
    }

    #[test]
    fn texture_direct_and_through_1_5_instance_image() {
        // 1.5: the image inside the profile, <init_from><ref>, sampler with instance_image.
        let profile = r##"<image id="img15"><init_from><ref>file:///textures/stone%20wall.png</ref></init_from></image>
            <newparam sid="samp"><sampler2D><instance_image url="#img15"/></sampler2D></newparam>
            <technique sid="t"><blinn><diffuse><texture texture="samp" texcoord="UV0"/></diffuse>
            <specular><texture texture="img" texcoord="UV0"/></specular></blinn></technique>"##;
        let (images, m, warnings) = one(profile, "");
        assert!(warnings.is_empty(), "{warnings:?}");
        let ids: Vec<&str> = images.iter().map(|i| i.id.as_str()).collect();
        assert_eq!(ids, ["img15", "img"]);
        assert_eq!(images[0].uri, "file:///textures/stone%20wall.png");
        assert_eq!(
            images[0].path.as_deref(),
            Some(Path::new("/textures/stone wall.png"))
        );
        assert_eq!(m.diffuse.texture, Some(TextureRef { image: 0 }));
        // The texture attribute names the image id directly.
        assert_eq!(m.specular.texture, Some(TextureRef { image: 1 }));
    }

    #[test]
    fn missing_images_are_a_warning_and_no_texture() {
        let profile = r##"<newparam sid="samp"><sampler2D><source>nowhere</source></sampler2D></newparam>
            <technique sid="t"><phong><diffuse><texture texture="samp" texcoord="UV0"/></diffuse>
            <specular><texture texture="no-such-image" texcoord="UV0"/></specular></phong></technique>"##;
        let (images, m, warnings) = one(profile, "");
        assert!(images.is_empty());
        assert_eq!(
            m.diffuse,
            Slot {
                color: [0.6, 0.6, 0.6, 1.0],
                texture: None
            }
        );
        assert_eq!(m.specular, Slot::BLACK);
        assert_eq!(warnings.len(), 2, "{warnings:?}");
        assert!(
            warnings[0].contains("texture \"samp\" leads to no <image>"),
            "{}",
            warnings[0]
        );
        assert!(warnings[0].starts_with("/scenes/t.dae:3: library_effects/effect[@id=fx]/profile_COMMON/technique[@sid=t]/phong/diffuse/texture:"), "{}", warnings[0]);
    }

    #[test]
    fn bump_extras_of_each_profile_are_normal_maps() {
        let params = r##"<newparam sid="nsurf"><surface type="2D"><init_from>img</init_from></surface></newparam>
            <newparam sid="nsamp"><sampler2D><source>nsurf</source></sampler2D></newparam>"##;
        let bump = r##"<bump><texture texture="nsamp" texcoord="UV0"/></bump>"##;
        for profile in BUMP_PROFILES {
            // In the technique's extra, as FCOLLADA, MAX3D and OpenCOLLADA write it.
            let inner = format!(
                r##"{params}<technique sid="t"><lambert/><extra><technique profile="{profile}">{bump}</technique></extra></technique>"##
            );
            let (images, m, _) = one(&inner, "");
            assert_eq!(m.normal_map, Some(TextureRef { image: 0 }), "{profile}");
            assert_eq!(images.len(), 1);
            // In the effect's extra.
            let outer =
                format!(r##"<extra><technique profile="{profile}">{bump}</technique></extra>"##);
            let (_, m, _) = one(
                &format!(r##"{params}<technique sid="t"><lambert/></technique>"##),
                &outer,
            );
            assert_eq!(
                m.normal_map,
                Some(TextureRef { image: 0 }),
                "{profile} (effect extra)"
            );
        }
        // Directly in an extra without a technique (OpenCOLLADA 3ds Max files have this).
        let bare =
            format!(r##"{params}<technique sid="t"><lambert/></technique><extra>{bump}</extra>"##);
        assert_eq!(one(&bare, "").1.normal_map, Some(TextureRef { image: 0 }));
        // Another profile's bump is not ours to read.
        let other = format!(
            r##"{params}<technique sid="t"><lambert/><extra><technique profile="SOMETOOL">{bump}</technique></extra></technique>"##
        );
        let (images, m, _) = one(&other, "");
        assert_eq!((m.normal_map, images.len()), (None, 0));
        // Height fields are used, with a warning.
        let height = format!(
            r##"{params}<technique sid="t"><lambert/><extra><technique profile="OpenCOLLADA"><bump bumptype="HEIGHTFIELD"><texture texture="nsamp"/></bump></technique></extra></technique>"##
        );
        let (_, m, warnings) = one(&height, "");
        assert!(m.normal_map.is_some());
        assert!(
            warnings.iter().any(|w| w.contains("height-field")),
            "{warnings:?}"
        );
    }

    #[test]
    fn double_sided_extras() {
        let extra = r##"<extra><technique profile="GOOGLEEARTH"><double_sided>1</double_sided></technique></extra>"##;
        assert!(one(&technique("lambert", ""), extra).1.double_sided);
        let off = r##"<extra><technique profile="MAX3D"><double_sided>0</double_sided></technique></extra>"##;
        assert!(!one(&technique("lambert", ""), off).1.double_sided);
    }

    #[test]
    fn transparency_rules() {
        use Opaque::*;
        use TransparentColor::*;
        let c = |r, g, b, a| Color([r, g, b, a]);
        let cases = [
            // (mode, transparent, transparency, by the rules, cooked)
            (AOne, c(1.0, 1.0, 1.0, 1.0), 0.5, 0.5, 0.5),
            (AOne, c(0.0, 0.0, 0.0, 0.25), 1.0, 0.25, 0.25),
            // Exporters' "transparency 0" with A_ONE: invisible by the rules, cooked opaque.
            (AOne, c(1.0, 1.0, 1.0, 1.0), 0.0, 0.0, 1.0),
            (AOne, Absent, 1.0, 1.0, 1.0),
            (AOne, Absent, 0.5, 0.5, 0.5),
            (AZero, c(0.0, 0.0, 0.0, 0.3), 1.0, 0.7, 0.7),
            (AZero, c(0.0, 0.0, 0.0, 1.0), 1.0, 0.0, 1.0),
            // Maya's default: RGB_ZERO with black, opaque.
            (RgbZero, c(0.0, 0.0, 0.0, 1.0), 1.0, 1.0, 1.0),
            (RgbZero, c(1.0, 1.0, 1.0, 1.0), 0.25, 0.75, 0.75),
            (RgbZero, c(0.5, 0.5, 0.5, 1.0), 1.0, 0.5, 0.5),
            (RgbZero, c(1.0, 1.0, 1.0, 1.0), 1.0, 0.0, 1.0),
            (RgbOne, c(1.0, 1.0, 1.0, 0.0), 0.4, 0.4, 0.4),
            (RgbOne, c(0.0, 0.0, 0.0, 1.0), 1.0, 0.0, 1.0),
            // Texture texels are taken as opaque for the mode.
            (AOne, Texture, 0.5, 0.5, 0.5),
            (RgbZero, Texture, 0.5, 1.0, 1.0),
            (AOne, Absent, f32::NAN, 1.0, 1.0),
        ];
        for (mode, color, t, rules, cooked) in cases {
            let got = opacity_by_rules(mode, color, t);
            assert!(
                (got - rules).abs() < 1e-6,
                "{mode:?} {color:?} {t}: {got} by the rules, want {rules}"
            );
            let got = opacity(mode, color, t);
            assert!(
                (got - cooked).abs() < 1e-6,
                "{mode:?} {color:?} {t}: cooked {got}, want {cooked}"
            );
        }
    }

    #[test]
    fn transparency_from_the_file() {
        let slots = |opaque: &str, color: &str, t: &str| {
            technique(
                "phong",
                &format!(
                    r##"<transparent{opaque}><color>{color}</color></transparent><transparency><float>{t}</float></transparency>"##
                ),
            )
        };
        let (_, m, warnings) = one(&slots("", "1 1 1 1", "0.4"), "");
        assert!((m.opacity - 0.4).abs() < 1e-6 && warnings.is_empty());
        let (_, m, warnings) = one(&slots(r##" opaque="RGB_ZERO""##, "0 0 0 1", "1"), "");
        assert_eq!(m.opacity, 1.0);
        assert!(warnings.is_empty(), "{warnings:?}");
        let (_, m, warnings) = one(&slots(r##" opaque="A_ONE""##, "1 1 1 1", "0"), "");
        assert_eq!(m.opacity, 1.0);
        assert_eq!(warnings.len(), 1);
        assert!(warnings[0].contains("cooked opaque"), "{}", warnings[0]);
        let (_, m, _) = one(&slots(r##" opaque="A_ZERO""##, "0 0 0 0.2", "1"), "");
        assert!((m.opacity - 0.8).abs() < 1e-6);
        let (_, m, warnings) = one(
            &technique(
                "lambert",
                r##"<transparent opaque="A_ONE"><texture texture="img"/></transparent><transparency><float>0.5</float></transparency>"##,
            ),
            "",
        );
        assert_eq!(m.opacity, 0.5);
        assert!(
            warnings.iter().any(|w| w.contains("transparency textures")),
            "{warnings:?}"
        );
    }

    #[test]
    fn materials_sharing_an_effect_keep_their_own_ids() {
        let body = r##"<library_images><image id="img"><init_from>a.png</init_from></image></library_images>
            <library_effects><effect id="fx"><profile_COMMON><technique sid="t"><lambert>
            <diffuse><texture texture="img"/></diffuse><transparency><float>0</float></transparency>
            </lambert></technique></profile_COMMON></effect></library_effects>
            <library_materials><material id="one"><instance_effect url="#fx"/></material>
            <material id="two"><instance_effect url="#fx"/></material></library_materials>"##;
        let (images, materials, warnings) = lower_doc(body).unwrap();
        assert_eq!(images.len(), 1);
        let ids: Vec<&str> = materials.iter().map(|m| m.id.as_str()).collect();
        assert_eq!(ids, ["one", "two"]);
        assert_eq!(materials[0].diffuse, materials[1].diffuse);
        assert_eq!(materials[0].diffuse.texture, Some(TextureRef { image: 0 }));
        // The effect is lowered once: one warning for its "invisible" transparency.
        assert_eq!(warnings.len(), 1, "{warnings:?}");
    }

    #[test]
    fn broken_and_unsupported_effects() {
        // A dangling effect url is an error that names the element and its line.
        let body = "<library_materials>\n<material id=\"m\"><instance_effect url=\"#nothing\"/></material></library_materials>";
        let err = lower_doc(body).unwrap_err().to_string();
        assert!(err.contains("/scenes/t.dae:2:"), "{err}");
        assert!(
            err.contains("library_materials/material[@id=m]/instance_effect"),
            "{err}"
        );
        assert!(err.contains("dangling url \"#nothing\""), "{err}");

        // Shader-only effects and materials without an effect fall back, under their own id.
        let body = r##"<library_effects><effect id="glsl"><profile_GLSL/></effect></library_effects>
            <library_materials><material id="a"><instance_effect url="#glsl"/></material><material id="b"/>
            <material name="no id"/></library_materials>"##;
        let (_, materials, warnings) = lower_doc(body).unwrap();
        let ids: Vec<&str> = materials.iter().map(|m| m.id.as_str()).collect();
        assert_eq!(ids, ["a", "b"]);
        assert_eq!(
            materials[0],
            Material {
                id: "a".into(),
                ..Material::fallback()
            }
        );
        assert_eq!(warnings.len(), 3, "{warnings:?}");
    }
}
