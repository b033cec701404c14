//! The analytic scenes of [`crate::reference`](mod@crate::reference) as COLLADA documents, for end-to-end tests
//! through the cooker: what the cooker makes of [`FlatScene::to_dae`] is
//! [`FlatScene::to_pack`].

use shadelab_format::LightKind;

use crate::collada::{
    self, Asset, Binding, Bump, Camera, Document, Effect, FloatStyle, Fov, Input, Value,
};
use crate::reference::{FlatScene, CUTOUT_FILE, NORMAL_MAP_FILE};

impl FlatScene {
    /// The scene as a COLLADA 1.4.1 document (Y up, metres): one `<triangles>` floor, a phong
    /// effect, the lights and the camera placed with `<lookat>`. Floats are written exactly
    /// ([`FloatStyle::Exact`]), so the cooked pack holds the f32 values of [`FlatScene::rounded`].
    pub fn to_dae(&self) -> String {
        let s = self.rounded();
        let (positions, normals, uvs, indices, _) = self.floor_mesh();
        let t = self.floor_translation().map(|v| v as f32);
        let mapped = self.normal_map.is_some();
        let cutout = self.cutout.is_some();
        let textured = mapped || cutout;
        let v3 = |v: glam::DVec3| v.as_vec3().to_array();
        let color = |c: [f64; 3]| Value::Color([c[0] as f32, c[1] as f32, c[2] as f32, 1.0]);
        let mut d = Document::in_memory(FloatStyle::Exact, &Asset::metres("Y_UP"));
        if textured {
            d.library("library_images");
            if mapped {
                d.image("flat_normal", NORMAL_MAP_FILE);
            }
            if cutout {
                d.image("flat_cutout", CUTOUT_FILE);
            }
            d.end();
        }
        let m = &s.material;
        let mut effect = Effect::new("floor-fx", "phong");
        effect.emission = Some(color(m.emission));
        effect.diffuse = Some(color(m.diffuse));
        effect.specular = Some(color(m.specular));
        effect.shininess = Some(m.shininess as f32);
        if mapped {
            effect.samplers = vec!["flat_normal"];
            effect.bump = Bump::Fcollada {
                image: "flat_normal",
                texcoord: "UV0",
            };
        }
        if cutout {
            effect.samplers.push("flat_cutout");
            effect.diffuse = Some(Value::Texture {
                image: "flat_cutout",
                texcoord: "UV0",
            });
        }
        d.library("library_effects").effect(&effect).end();
        d.library("library_materials")
            .material("floor-mat", "floor-fx")
            .end();
        d.library("library_geometries")
            .geometry("floor", "floor")
            .source("floor-pos", &positions, &["X", "Y", "Z"])
            .source("floor-nrm", &normals, &["X", "Y", "Z"]);
        let mut inputs = vec![
            Input::new("VERTEX", "floor-vtx", 0),
            Input::new("NORMAL", "floor-nrm", 0),
        ];
        if textured {
            d.source("floor-uv", &uvs, &["S", "T"]);
            inputs.push(Input::new("TEXCOORD", "floor-uv", 0).set(0));
        }
        let colors = self.floor_colors();
        if let Some(c) = &colors {
            d.source("floor-col", c, &["R", "G", "B", "A"]);
            inputs.push(Input::new("COLOR", "floor-col", 0).set(0));
        }
        d.vertices("floor-vtx", "floor-pos")
            .primitive("triangles", "floor", indices.len() / 3, &inputs)
            .indices("p", &indices)
            .end()
            .end_geometry()
            .end();
        d.library("library_lights");
        for (i, l) in s.lights.iter().enumerate() {
            let c = l.color.map(|c| c as f32);
            let attenuation = [l.kc as f32, l.kl as f32, l.kq as f32];
            let kind = match l.kind {
                LightKind::Ambient => collada::LightKind::Ambient,
                LightKind::Directional => collada::LightKind::Directional,
                LightKind::Point => collada::LightKind::Point(attenuation),
                LightKind::Spot => collada::LightKind::Spot(
                    attenuation,
                    l.falloff_angle as f32,
                    l.falloff_exponent as f32,
                ),
            };
            d.light(&format!("light{i}"), kind, c);
        }
        d.end();
        d.library("library_cameras")
            .camera(&Camera {
                id: "camera",
                fov: Fov::Y(s.yfov_deg as f32),
                aspect: None,
                znear: s.znear as f32,
                zfar: 1000.0,
            })
            .end();
        d.visual_scene("scene")
            .node("Floor")
            .translate(None, t)
            .instance_geometry(
                "floor",
                &[Binding {
                    symbol: "floor",
                    target: "floor-mat",
                    texcoord: textured.then_some("UV0"),
                }],
            )
            .end();
        for (i, l) in s.lights.iter().enumerate() {
            let up = if l.direction.normalize_or_zero().y.abs() > 0.9 {
                [0.0, 0.0, -1.0]
            } else {
                [0.0, 1.0, 0.0]
            };
            d.node(&format!("Light{i}"))
                .lookat(None, v3(l.position), v3(l.position + l.direction), up)
                .instance_light(&format!("light{i}"))
                .end();
        }
        d.node("Camera")
            .lookat(None, v3(s.eye), v3(s.target), [0.0, 1.0, 0.0])
            .instance_camera("camera")
            .end();
        d.end_visual_scene().scene("scene");
        d.into_string()
    }
}
