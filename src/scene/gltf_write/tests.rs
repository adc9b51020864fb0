//! The writer's tests: every generator round-trips through `.gltf` and `.glb`, features the
//! generators do not use, errors, and the checked-in scenes.

use glam::{Affine2, Affine3A, Mat4, Vec2, Vec3, Vec4, Vec4Swizzles};

use super::*;
use crate::materials::{AlphaMode, Texture, WrapMode};
use crate::scene::gltf::load;
use crate::scene::{Instance, Mesh};

/// A fresh scratch folder for one test.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("restir-gltf-write-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("scratch folder");
    dir
}

fn close(a: f32, b: f32, tolerance: f32) -> bool {
    (a - b).abs() <= tolerance * (1.0 + a.abs().max(b.abs()))
}

fn close3(a: Vec3, b: Vec3, tolerance: f32) -> bool {
    (0..3).all(|i| close(a[i], b[i], tolerance))
}

fn close_affine(a: &Affine3A, b: &Affine3A, tolerance: f32) -> bool {
    let (a, b) = (
        Mat4::from(*a).to_cols_array(),
        Mat4::from(*b).to_cols_array(),
    );
    a.iter().zip(&b).all(|(x, y)| close(*x, *y, tolerance))
}

/// One triangle corner with every attribute the mesh has.
#[derive(Debug)]
struct Corner {
    position: Vec3,
    normal: Option<Vec3>,
    tangent: Option<Vec4>,
    uv: [Option<Vec2>; 2],
}

impl Corner {
    /// Equal within float tolerance (the loader renormalises normals and tangents).
    fn close_to(&self, other: &Corner) -> bool {
        let v3 = |a: Option<Vec3>, b: Option<Vec3>| match (a, b) {
            (Some(a), Some(b)) => close3(a, b, 1e-6),
            (a, b) => a.is_none() && b.is_none(),
        };
        let v4 = |a: Option<Vec4>, b: Option<Vec4>| match (a, b) {
            (Some(a), Some(b)) => a.abs_diff_eq(b, 1e-6),
            (a, b) => a.is_none() && b.is_none(),
        };
        close3(self.position, other.position, 1e-6)
            && v3(self.normal, other.normal)
            && v4(self.tangent, other.tangent)
            && v3(
                self.uv[0].map(|u| u.extend(0.0)),
                other.uv[0].map(|u| u.extend(0.0)),
            )
            && v3(
                self.uv[1].map(|u| u.extend(0.0)),
                other.uv[1].map(|u| u.extend(0.0)),
            )
    }
}

/// The mesh's triangles as (material, corners), grouped by material (stable): the order a
/// loader that concatenates primitives returns them in.
fn triangles(mesh: &Mesh) -> Vec<(u32, [Corner; 3])> {
    let mut order: Vec<usize> = (0..mesh.indices.len()).collect();
    order.sort_by_key(|&t| mesh.material_of_triangle[t]);
    order
        .into_iter()
        .map(|t| {
            let corners = mesh.indices[t].map(|v| {
                let v = v as usize;
                Corner {
                    position: mesh.positions[v],
                    normal: mesh.normals.as_ref().map(|n| n[v]),
                    tangent: mesh.tangents.as_ref().map(|n| n[v]),
                    uv: [0, 1].map(|s| mesh.uvs[s].as_ref().map(|u| u[v])),
                }
            });
            (mesh.material_of_triangle[t], corners)
        })
        .collect()
}

fn same_ref(a: &Option<TextureRef>, b: &Option<TextureRef>) -> bool {
    match (a, b) {
        (None, None) => true,
        (Some(a), Some(b)) => {
            a.texture == b.texture
                && a.tex_coord == b.tex_coord
                && a.transform.abs_diff_eq(b.transform, 1e-5)
        }
        _ => false,
    }
}

/// Asserts that `loaded` holds `expected` (within float tolerance), naming the first
/// difference.
fn assert_same_scene(what: &str, expected: &Scene, loaded: &Scene) {
    assert!(
        loaded.warnings.is_empty(),
        "{what}: loader warnings {:?}",
        loaded.warnings
    );
    assert_eq!(
        expected.meshes.len(),
        loaded.meshes.len(),
        "{what}: mesh count"
    );
    for (e, l) in expected.meshes.iter().zip(&loaded.meshes) {
        assert_eq!(e.name, l.name, "{what}: mesh name");
        let (te, tl) = (triangles(e), triangles(l));
        assert_eq!(te.len(), tl.len(), "{what}/{}: triangle count", e.name);
        for (i, (a, b)) in te.iter().zip(&tl).enumerate() {
            assert!(
                a.0 == b.0 && a.1.iter().zip(&b.1).all(|(x, y)| x.close_to(y)),
                "{what}/{}: triangle {i} (material, corners)\nexpected {a:?}\nloaded   {b:?}",
                e.name
            );
        }
    }
    assert_eq!(
        expected.instances.len(),
        loaded.instances.len(),
        "{what}: instances"
    );
    for (e, l) in expected.instances.iter().zip(&loaded.instances) {
        assert_eq!((e.mesh, &e.name), (l.mesh, &l.name), "{what}: instance");
        assert!(
            close_affine(&e.world_from_object, &l.world_from_object, 1e-6),
            "{what}: instance {}: expected {:?}, loaded {:?}",
            e.name,
            e.world_from_object,
            l.world_from_object
        );
    }
    assert_eq!(
        expected.materials.len(),
        loaded.materials.len(),
        "{what}: materials"
    );
    for (e, l) in expected.materials.iter().zip(&loaded.materials) {
        let same = e.name == l.name
            && e.base_color.abs_diff_eq(l.base_color, 1e-7)
            && e.metallic == l.metallic
            && e.roughness == l.roughness
            && close3(e.emissive, l.emissive, 1e-6)
            && e.normal_scale == l.normal_scale
            && e.specular == l.specular
            && e.specular_color == l.specular_color
            && e.double_sided == l.double_sided
            && e.alpha_mode == l.alpha_mode
            && same_ref(&e.base_color_texture, &l.base_color_texture)
            && same_ref(&e.metallic_roughness_texture, &l.metallic_roughness_texture)
            && same_ref(&e.emissive_texture, &l.emissive_texture)
            && same_ref(&e.normal_texture, &l.normal_texture)
            && same_ref(&e.specular_texture, &l.specular_texture)
            && same_ref(&e.specular_color_texture, &l.specular_color_texture);
        assert!(same, "{what}: material\nexpected {e:?}\nloaded   {l:?}");
    }
    assert_eq!(
        expected.textures.len(),
        loaded.textures.len(),
        "{what}: textures"
    );
    for (e, l) in expected.textures.iter().zip(&loaded.textures) {
        assert_eq!(
            (&e.name, e.width, e.height, e.wrap_s, e.wrap_t, e.nearest),
            (&l.name, l.width, l.height, l.wrap_s, l.wrap_t, l.nearest),
            "{what}: texture"
        );
        // 8-bit exact texels come back exactly; others within half a 16-bit step.
        let worst = e
            .texels
            .iter()
            .zip(&l.texels)
            .map(|(a, b)| (*a - *b).abs().max_element())
            .fold(0.0f32, f32::max);
        assert!(
            worst <= 0.5 / 65535.0 + 1e-7,
            "{what}: texture {}: texel error {worst}",
            e.name
        );
    }
    assert_eq!(
        expected.cameras.len(),
        loaded.cameras.len(),
        "{what}: cameras"
    );
    for (e, l) in expected.cameras.iter().zip(&loaded.cameras) {
        assert_eq!(e.name, l.name, "{what}: camera name");
        assert!(
            close(e.yfov, l.yfov, 1e-7),
            "{what}: camera {} yfov",
            e.name
        );
        assert!(
            close_affine(&e.world_from_camera, &l.world_from_camera, 1e-5),
            "{what}: camera {}: expected {:?}, loaded {:?}",
            e.name,
            e.world_from_camera,
            l.world_from_camera
        );
    }
    assert_eq!(expected.lights.len(), loaded.lights.len(), "{what}: lights");
    for (e, l) in expected.lights.iter().zip(&loaded.lights) {
        let same = e.name == l.name
            && e.kind == l.kind
            && close3(e.intensity, l.intensity, 1e-6)
            && close3(e.position, l.position, 1e-6)
            && close3(e.direction, l.direction, 1e-5)
            && e.range == l.range;
        assert!(same, "{what}: light\nexpected {e:?}\nloaded   {l:?}");
    }
}

fn round_trip(what: &str, scene: &Scene, extension: &str) {
    let dir = scratch(what);
    let path = dir.join(format!("{what}.{extension}"));
    write_gltf(scene, &path).unwrap_or_else(|e| panic!("{what}: write failed: {e}"));
    let loaded = load(&path).unwrap_or_else(|e| panic!("{what}: load failed: {e}"));
    assert_same_scene(what, scene, &loaded);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn every_generator_round_trips_through_gltf() {
    for (name, scene) in generate::test_scenes() {
        round_trip(name, &scene, "gltf");
    }
    round_trip("default", &generate::default_scene(), "gltf");
    round_trip("many_lights", &generate::many_lights(3000, 4), "gltf");
}

#[test]
fn every_generator_round_trips_through_glb() {
    for (name, scene) in generate::test_scenes() {
        round_trip(&format!("{name}_glb"), &scene, "glb");
    }
    round_trip("default_glb", &generate::default_scene(), "GLB");
}

/// A scene that uses what the generators do not: tangents, a second uv set, texture
/// transforms (also on the normal texture), a 16-bit texture, specular colour, double-sided
/// and dim emitters, an empty-name path component, alpha modes (MASK with a cutoff, BLEND).
fn feature_scene() -> Scene {
    let mut scene = generate::textured_emitter();
    let gradient = Texture {
        name: "gradient 16-bit".to_string(),
        width: 3,
        height: 2,
        texels: (0..6)
            .map(|i| Vec4::new(i as f32 / 7.0, 0.3, 1.0 - i as f32 / 11.0, 0.5))
            .collect(),
        wrap_s: WrapMode::MirroredRepeat,
        wrap_t: WrapMode::Repeat,
        nearest: false,
    };
    scene.textures.push(gradient);
    let transformed = |texture: u32, tex_coord: u32, r: f32, s: Vec2| TextureRef {
        texture,
        tex_coord,
        transform: crate::scene::gltf::texture_transform_affine(Vec2::new(0.25, -0.5), r, s),
    };
    let floor = &mut scene.materials[0];
    floor.base_color_texture = Some(transformed(1, 1, 0.7, Vec2::new(2.0, -3.0)));
    floor.metallic_roughness_texture = Some(TextureRef::new(1));
    floor.normal_texture = Some(transformed(1, 0, -1.2, Vec2::new(0.5, 0.5)));
    floor.normal_scale = 0.8;
    floor.specular = 0.6;
    floor.specular_color = Vec3::new(1.2, 0.9, 0.4);
    floor.specular_color_texture = Some(TextureRef::new(0));
    floor.specular_texture = Some(TextureRef::new(1));
    floor.double_sided = true;
    floor.emissive = Vec3::new(0.25, 0.5, 0.0);
    floor.alpha_mode = AlphaMode::Mask { cutoff: 0.375 };
    scene.materials[1].alpha_mode = AlphaMode::Blend;
    let mesh = &mut scene.meshes[0];
    let n = mesh.positions.len();
    mesh.tangents = Some(
        (0..n)
            .map(|i| Vec4::new(1.0, 0.0, 0.0, if i % 2 == 0 { 1.0 } else { -1.0 }))
            .collect(),
    );
    mesh.uvs[1] = Some((0..n).map(|i| Vec2::new(i as f32 * 0.1, 2.0)).collect());
    scene.meshes[0].positions.push(Vec3::splat(9.0)); // an unreferenced vertex is kept
    if let Some(t) = scene.meshes[0].tangents.as_mut() {
        t.push(Vec4::X.xyz().extend(1.0));
    }
    for set in scene.meshes[0].uvs.iter_mut().flatten() {
        set.push(Vec2::ZERO);
    }
    if let Some(nrm) = scene.meshes[0].normals.as_mut() {
        nrm.push(Vec3::Y);
    }
    scene
}

#[test]
fn material_features_round_trip() {
    let scene = feature_scene();
    round_trip("features", &scene, "gltf");
    round_trip("features_glb", &scene, "glb");
}

#[test]
fn extensions_used_lists_what_is_used() {
    let dir = scratch("extensions");
    let path = dir.join("scene with space.gltf");
    write_gltf(&generate::punctual_lights(), &path).expect("write");
    let text = std::fs::read_to_string(&path).expect("read back");
    let root = json::Root::from_str(&text).expect("valid glTF JSON");
    // The scene has punctual lights, materials with specularFactor 0 and none brighter than 1.
    assert_eq!(
        root.extensions_used,
        vec![
            "KHR_lights_punctual".to_string(),
            "KHR_materials_specular".to_string()
        ]
    );
    assert!(root.extensions_required.is_empty());
    assert_eq!(
        root.buffers[0].uri.as_deref(),
        Some("scene%20with%20space.bin")
    );
    assert!(dir.join("scene with space.bin").exists());
    let cornell = generate::cornell_box();
    write_gltf(&cornell, &path).expect("write");
    let root = json::Root::from_str(&std::fs::read_to_string(&path).expect("read")).expect("json");
    assert!(root
        .extensions_used
        .contains(&"KHR_materials_emissive_strength".to_string()));
    // The light's emission (17, 12, 4) is written as factor (1, 12/17, 4/17) × strength 17.
    let light = root
        .materials
        .iter()
        .find(|m| m.name.as_deref() == Some("light"))
        .expect("light material");
    assert_eq!(light.emissive_factor.0[0], 1.0);
    let strength = light
        .extensions
        .as_ref()
        .and_then(|e| e.emissive_strength.as_ref())
        .map(|s| s.emissive_strength.0);
    assert_eq!(strength, Some(17.0));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn inconsistent_scenes_are_errors_not_panics() {
    let dir = scratch("invalid");
    let path = dir.join("bad.gltf");
    let mut bad_material = generate::cornell_box();
    bad_material.meshes[0].material_of_triangle[0] = 99;
    let mut bad_index = generate::cornell_box();
    bad_index.meshes[0].indices[0] = [0, 1, 1000];
    let mut bad_instance = generate::cornell_box();
    bad_instance.instances[0].mesh = 42;
    let mut bad_texture = generate::textured_emitter();
    bad_texture.textures[0].texels.pop();
    let mut bad_normals = generate::glossy();
    if let Some(n) = bad_normals.meshes[1].normals.as_mut() {
        n.pop();
    }
    let mut nan_cutoff = generate::cornell_box();
    nan_cutoff.materials[0].alpha_mode = AlphaMode::Mask { cutoff: f32::NAN };
    let mut shear = generate::textured_emitter();
    if let Some(r) = shear.materials[1].emissive_texture.as_mut() {
        r.transform = Affine2::from_cols_array(&[1.0, 0.0, 0.5, 1.0, 0.0, 0.0]);
    }
    for (what, scene) in [
        ("material", bad_material),
        ("index", bad_index),
        ("instance", bad_instance),
        ("texture", bad_texture),
        ("normals", bad_normals),
        ("shear", shear),
        ("alphaCutoff", nan_cutoff),
    ] {
        match write_gltf(&scene, &path) {
            Err(WriteError::InvalidScene(_)) => {}
            other => panic!("{what}: expected InvalidScene, got {other:?}"),
        }
    }
    assert!(matches!(
        write_gltf(&generate::cornell_box(), Path::new("/")),
        Err(WriteError::NoFileName(_))
    ));
    let missing = dir.join("no such folder").join("x.gltf");
    assert!(matches!(
        write_gltf(&generate::cornell_box(), &missing),
        Err(WriteError::Io { .. })
    ));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn meshes_without_triangles_are_left_out() {
    let expected = generate::cornell_box();
    let mut scene = expected.clone();
    scene.meshes.push(Mesh {
        name: "empty".to_string(),
        ..Mesh::default()
    });
    scene.instances.push(Instance {
        mesh: (scene.meshes.len() - 1) as u32,
        world_from_object: Affine3A::IDENTITY,
        name: "nothing".to_string(),
    });
    let dir = scratch("empty");
    let path = dir.join("empty.glb");
    write_gltf(&scene, &path).expect("write");
    let loaded = load(&path).expect("load");
    assert_same_scene("empty", &expected, &loaded);
    std::fs::remove_dir_all(&dir).ok();
}

/// Folder of the checked-in test scenes.
fn scenes_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes")
}

#[test]
fn checked_in_scenes_match_their_generators() {
    for (name, scene) in generate::test_scenes() {
        let path = scenes_dir().join(format!("{name}.gltf"));
        let loaded = load(&path).unwrap_or_else(|e| {
            panic!("{name}: {e} (rewrite the files with `restir generate --kind test-scenes --output scenes/`)")
        });
        assert_same_scene(name, &scene, &loaded);
    }
}

#[test]
fn test_scenes_are_written_into_a_folder() {
    let dir = scratch("test-scenes").join("made by the writer");
    let paths = write_test_scenes(&dir).expect("write");
    let scenes = generate::test_scenes();
    assert_eq!(paths.len(), scenes.len(), "paths: {paths:?}");
    for ((name, scene), path) in scenes.iter().zip(&paths) {
        assert_eq!(*path, dir.join(format!("{name}.gltf")));
        let loaded = load(path).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_same_scene(name, scene, &loaded);
    }
    // A file where the folder should be is an error naming it.
    let file = paths[0].clone();
    match write_test_scenes(&file) {
        Err(WriteError::Io { path, .. }) => assert_eq!(path, file),
        other => panic!(
            "expected an I/O error naming {}, got {other:?}",
            file.display()
        ),
    }
    std::fs::remove_dir_all(dir.parent().expect("scratch")).ok();
}
