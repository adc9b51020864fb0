//! `restir info`: a human-readable summary of a loaded scene (counts, bounds, problems).

use std::fmt::Write as _;

use super::{PunctualKind, Scene};
use crate::materials::AlphaMode;

/// Number of world triangles whose material emits (instances counted as often as placed).
pub fn emissive_world_triangle_count(scene: &Scene) -> usize {
    let emissive_per_mesh: Vec<usize> = scene
        .meshes
        .iter()
        .map(|mesh| {
            mesh.material_of_triangle
                .iter()
                .filter(|&&m| {
                    scene
                        .materials
                        .get(m as usize)
                        .is_some_and(|mat| mat.is_emissive())
                })
                .count()
        })
        .collect();
    scene
        .instances
        .iter()
        .filter_map(|i| emissive_per_mesh.get(i.mesh as usize))
        .sum()
}

/// At most this many alpha materials are named in the report (a forest has thousands).
const ALPHA_NAMES_SHOWN: usize = 10;

/// The materials with an alpha mode, as one report line: how many, by mode, with the names (and
/// MASK cutoffs) of the first [`ALPHA_NAMES_SHOWN`].
fn alpha_line(scene: &Scene) -> String {
    let (mut mask, mut blend) = (0usize, 0usize);
    let mut names = Vec::new();
    for m in &scene.materials {
        match m.alpha_mode {
            AlphaMode::Opaque => continue,
            AlphaMode::Mask { cutoff } => {
                mask += 1;
                names.push(format!("\"{}\" mask {cutoff}", m.name));
            }
            AlphaMode::Blend => {
                blend += 1;
                names.push(format!("\"{}\" blend", m.name));
            }
        }
    }
    let mut line = format!(
        "alpha materials: {} (mask {mask}, blend {blend})",
        mask + blend
    );
    if !names.is_empty() {
        let more = names.len().saturating_sub(ALPHA_NAMES_SHOWN);
        names.truncate(ALPHA_NAMES_SHOWN);
        let _ = write!(line, ": {}", names.join(", "));
        if more > 0 {
            let _ = write!(line, " and {more} more");
        }
    }
    line
}

/// A multi-line report on `scene` (loaded from `label`): counts of meshes, instances, world
/// triangles (all and emissive), punctual lights by kind, materials (and those with alpha, by
/// mode), textures and cameras (with
/// their names), the world bounds, and every warning from loading ("problems: none" if there
/// were none). Ends with a newline.
pub fn report(scene: &Scene, label: &str) -> String {
    let mut out = String::new();
    let (mut point, mut spot, mut directional) = (0usize, 0usize, 0usize);
    for light in &scene.lights {
        match light.kind {
            PunctualKind::Point => point += 1,
            PunctualKind::Spot { .. } => spot += 1,
            PunctualKind::Directional => directional += 1,
        }
    }
    // Writing to a String cannot fail.
    let _ = writeln!(out, "scene: {label}");
    let _ = writeln!(out, "meshes: {}", scene.meshes.len());
    let _ = writeln!(out, "instances: {}", scene.instances.len());
    let _ = writeln!(out, "world triangles: {}", scene.world_triangle_count());
    let _ = writeln!(
        out,
        "emissive world triangles: {}",
        emissive_world_triangle_count(scene)
    );
    let _ = writeln!(
        out,
        "punctual lights: {} (point {point}, spot {spot}, directional {directional})",
        scene.lights.len()
    );
    let _ = writeln!(out, "materials: {}", scene.materials.len());
    let _ = writeln!(out, "{}", alpha_line(scene));
    let _ = writeln!(out, "textures: {}", scene.textures.len());
    if scene.cameras.is_empty() {
        let _ = writeln!(out, "cameras: 0 (a framing camera will be made)");
    } else {
        let names: Vec<String> = scene
            .cameras
            .iter()
            .map(|c| format!("\"{}\"", c.name))
            .collect();
        let _ = writeln!(
            out,
            "cameras: {} ({})",
            scene.cameras.len(),
            names.join(", ")
        );
    }
    let bounds = scene.bounds();
    if bounds.is_empty() {
        let _ = writeln!(out, "bounds: empty");
    } else {
        let (min, max) = (bounds.min, bounds.max);
        let _ = writeln!(
            out,
            "bounds: min ({}, {}, {}) max ({}, {}, {}), diagonal {}",
            min.x,
            min.y,
            min.z,
            max.x,
            max.y,
            max.z,
            bounds.diagonal()
        );
    }
    if scene.warnings.is_empty() {
        let _ = writeln!(out, "problems: none");
    } else {
        let _ = writeln!(out, "problems found ({}):", scene.warnings.len());
        for w in &scene.warnings {
            let _ = writeln!(out, "  - {w}");
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    #[test]
    fn report_counts_the_fixture_scene() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/loader/scene.gltf");
        let scene = crate::scene::load(&path).expect("fixture loads");
        let text = report(&scene, "scene.gltf");
        for line in [
            "scene: scene.gltf",
            "meshes: 2",
            "instances: 3",
            // Quad (3 triangles) twice, Lamp (1 triangle) once.
            "world triangles: 7",
            "emissive world triangles: 1",
            "punctual lights: 3 (point 1, spot 1, directional 1)",
            "materials: 3",
            "alpha materials: 0 (mask 0, blend 0)",
            "textures: 1",
            "cameras: 1 (\"MainCam\")",
            "problems found (2):",
            "  - mesh \"Quad\": 1 zero-area triangle dropped",
        ] {
            assert!(
                text.lines().any(|l| l == line),
                "expected the line {line:?} in the report:\n{text}"
            );
        }
    }

    #[test]
    fn report_lists_alpha_materials_by_mode() {
        let material = |name: &str, alpha_mode| crate::materials::Material {
            name: name.to_string(),
            alpha_mode,
            ..crate::materials::Material::default()
        };
        let scene = Scene {
            materials: vec![
                material("leaf", AlphaMode::Mask { cutoff: 0.25 }),
                material("wall", AlphaMode::Opaque),
                material("glass", AlphaMode::Blend),
                material("fence", AlphaMode::Mask { cutoff: 0.5 }),
            ],
            ..Scene::default()
        };
        let text = report(&scene, "alpha");
        let line = "alpha materials: 3 (mask 2, blend 1): \"leaf\" mask 0.25, \"glass\" blend, \
                    \"fence\" mask 0.5";
        assert!(
            text.lines().any(|l| l == line),
            "expected the line {line:?} in the report:\n{text}"
        );
        // Many: the first ones named, the rest counted.
        let many = Scene {
            materials: (0..25)
                .map(|i| material(&format!("leaf{i}"), AlphaMode::Blend))
                .collect(),
            ..Scene::default()
        };
        let text = report(&many, "forest");
        let names: Vec<String> = (0..ALPHA_NAMES_SHOWN)
            .map(|i| format!("\"leaf{i}\" blend"))
            .collect();
        let line = format!(
            "alpha materials: 25 (mask 0, blend 25): {} and {} more",
            names.join(", "),
            25 - ALPHA_NAMES_SHOWN
        );
        assert!(
            text.lines().any(|l| l == line),
            "expected the line {line:?} in the report:\n{text}"
        );
    }

    #[test]
    fn empty_scene_reports_no_problems() {
        let text = report(&Scene::default(), "empty");
        assert!(text.contains("problems: none"), "{text}");
        assert!(text.contains("bounds: empty"), "{text}");
        assert!(text.contains("cameras: 0"), "{text}");
    }
}
