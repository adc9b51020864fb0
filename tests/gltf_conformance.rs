//! glTF files that the Khronos glTF validator accepts but that the `gltf` crate's strict reading
//! alone would refuse: one small file per class in `tests/gltf_conformance/`. Each must load
//! with the values it was written with (triangles, vertex positions, material values, and a
//! warning where something is ignored) and render a few pixels without NaN through the library.
//!
//! The files are written by [`cases`]; `checked_in_files_match_their_generator` keeps them in
//! step, and rewrites them when `RESTIR_UPDATE_CONFORMANCE` is set.

use std::path::{Path, PathBuf};

use base64::Engine as _;
use restir::film::AovSet;
use restir::glam::{Vec2, Vec3, Vec4};
use restir::integrators::{self, Budget, IntegratorSettings, RenderSettings};
use restir::scene::{self, PunctualKind, PunctualLight, Scene};
use restir::world::World;

/// Folder of the checked-in files.
fn dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/gltf_conformance")
}

fn f32s(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

fn u16s(v: &[u16]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

fn u32s(v: &[u32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

/// Packs `elements` of `size` bytes each at `stride` bytes apart (zero padding between).
fn strided(elements: &[&[u8]], stride: usize) -> Vec<u8> {
    let mut out = Vec::new();
    for e in elements {
        let start = out.len();
        out.extend_from_slice(e);
        out.resize(start + stride, 0);
    }
    out
}

/// The binary part of a document being written: buffer views appended at 4-byte boundaries.
#[derive(Default)]
struct Bin {
    bytes: Vec<u8>,
    views: Vec<String>,
    /// Write the buffer's and views' integers with a fraction part (`48.0`).
    floats: bool,
}

impl Bin {
    /// The unit quad's positions and indices as two buffer views.
    fn quad(&mut self) -> (usize, usize) {
        let pos = self.view(&f32s(&QUAD.concat()), r#","target":34962"#);
        let idx = self.view(&u16s(&[0, 1, 2, 2, 1, 3]), r#","target":34963"#);
        (pos, idx)
    }

    /// Appends `data` as a buffer view; `extra` holds more members (`,"byteStride":8`).
    fn view(&mut self, data: &[u8], extra: &str) -> usize {
        self.bytes.resize(self.bytes.len().div_ceil(4) * 4, 0);
        let f = if self.floats { ".0" } else { "" };
        self.views.push(format!(
            r#"{{"buffer":0{f},"byteOffset":{}{f},"byteLength":{}{f}{extra}}}"#,
            self.bytes.len(),
            data.len()
        ));
        self.bytes.extend_from_slice(data);
        self.views.len() - 1
    }

    /// The document, pretty-printed: `body` holds the top-level members besides `asset`,
    /// `buffers` and `bufferViews`.
    fn document(mut self, body: &str) -> String {
        self.bytes.resize(self.bytes.len().div_ceil(4) * 4, 0);
        let b64 = base64::engine::general_purpose::STANDARD.encode(&self.bytes);
        let f = if self.floats { ".0" } else { "" };
        let text = format!(
            r#"{{"asset":{{"version":"2.0","generator":"restir tests/gltf_conformance.rs"}},
            "buffers":[{{"byteLength":{}{f},"uri":"data:application/octet-stream;base64,{b64}"}}],
            "bufferViews":[{}],{body}}}"#,
            self.bytes.len(),
            self.views.join(",")
        );
        let value: gltf::json::Value = gltf::json::deserialize::from_str(&text)
            .unwrap_or_else(|e| panic!("generator wrote invalid JSON: {e}\n{text}"));
        gltf::json::serialize::to_string_pretty(&value).expect("serialises") + "\n"
    }
}

/// The unit quad in the z = 0 plane, facing +Z, as two triangles over four vertices.
const QUAD: [[f32; 3]; 4] = [
    [0.0, 0.0, 0.0],
    [1.0, 0.0, 0.0],
    [0.0, 1.0, 0.0],
    [1.0, 1.0, 0.0],
];
const QUAD_TRIANGLES: [[u32; 3]; 2] = [[0, 1, 2], [2, 1, 3]];

/// One node with mesh 0 in scene 0.
const ONE_NODE: &str = r#""scene":0,"scenes":[{"nodes":[0]}],"nodes":[{"mesh":0}]"#;

/// Accessors without a buffer view: zeros with sparse substitutions, for POSITION, NORMAL,
/// TEXCOORD_0, TANGENT and the indices, with all three sparse index types; TEXCOORD_1 is zeros
/// alone.
fn sparse_without_buffer_view() -> String {
    let mut bin = Bin::default();
    let pos_i = bin.view(&[1, 2, 3], "");
    let pos_v = bin.view(&f32s(&QUAD[1..].concat()), "");
    let nrm_i = bin.view(&u16s(&[0, 1, 2, 3]), "");
    let nrm_v = bin.view(&f32s(&[0.0, 0.0, 1.0].repeat(4)), "");
    let uv_i = bin.view(&u32s(&[1, 2, 3]), "");
    let uv_v = bin.view(&f32s(&[1.0, 0.0, 0.0, 1.0, 1.0, 1.0]), "");
    let idx_i = bin.view(&[1, 2, 3, 4, 5], "");
    let idx_v = bin.view(&u16s(&[1, 2, 2, 1, 3]), "");
    let tan_i = bin.view(&u16s(&[0, 1, 2, 3]), "");
    let tan_v = bin.view(&f32s(&[1.0, 0.0, 0.0, 1.0].repeat(4)), "");
    bin.document(&format!(
        r#"{ONE_NODE},
        "meshes":[{{"name":"SparseZeros","primitives":[{{"attributes":{{"POSITION":0,"NORMAL":1,"TEXCOORD_0":2,"TEXCOORD_1":4,"TANGENT":5}},"indices":3}}]}}],
        "accessors":[
          {{"componentType":5126,"count":4,"type":"VEC3","min":[0,0,0],"max":[1,1,0],
            "sparse":{{"count":3,"indices":{{"bufferView":{pos_i},"componentType":5121}},"values":{{"bufferView":{pos_v}}}}}}},
          {{"componentType":5126,"count":4,"type":"VEC3",
            "sparse":{{"count":4,"indices":{{"bufferView":{nrm_i},"componentType":5123}},"values":{{"bufferView":{nrm_v}}}}}}},
          {{"componentType":5126,"count":4,"type":"VEC2",
            "sparse":{{"count":3,"indices":{{"bufferView":{uv_i},"componentType":5125}},"values":{{"bufferView":{uv_v}}}}}}},
          {{"componentType":5123,"count":6,"type":"SCALAR",
            "sparse":{{"count":5,"indices":{{"bufferView":{idx_i},"componentType":5121}},"values":{{"bufferView":{idx_v}}}}}}},
          {{"componentType":5126,"count":4,"type":"VEC2"}},
          {{"componentType":5126,"count":4,"type":"VEC4",
            "sparse":{{"count":4,"indices":{{"bufferView":{tan_i},"componentType":5123}},"values":{{"bufferView":{tan_v}}}}}}}
        ]"#
    ))
}

/// Accessors with a buffer view whose sparse values replace some of its elements.
fn sparse_substitution() -> String {
    let mut bin = Bin::default();
    let far = [9.0f32, 9.0, 9.0];
    let pos = bin.view(
        &f32s(&[QUAD[0], far, QUAD[2], far].concat()),
        r#","target":34962"#,
    );
    let pos_i = bin.view(&u16s(&[1, 3]), "");
    let pos_v = bin.view(&f32s(&[QUAD[1], QUAD[3]].concat()), "");
    let nrm = bin.view(
        &f32s(&[[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]].concat().repeat(2)),
        r#","target":34962"#,
    );
    let nrm_i = bin.view(&[1, 3], "");
    let nrm_v = bin.view(&f32s(&[0.0, 0.0, 1.0].repeat(2)), "");
    let uv = bin.view(
        &f32s(&[0.0, 0.0, 7.0, 7.0, 0.0, 1.0, 7.0, 7.0]),
        r#","target":34962"#,
    );
    let uv_i = bin.view(&u32s(&[1, 3]), "");
    let uv_v = bin.view(&f32s(&[1.0, 0.0, 1.0, 1.0]), "");
    let idx = bin.view(&u32s(&[0, 1, 2, 0, 0, 0]), r#","target":34963"#);
    let idx_i = bin.view(&[3, 4, 5], "");
    let idx_v = bin.view(&u32s(&[2, 1, 3]), "");
    bin.document(&format!(
        r#"{ONE_NODE},
        "meshes":[{{"name":"SparseEdits","primitives":[{{"attributes":{{"POSITION":0,"NORMAL":1,"TEXCOORD_0":2}},"indices":3}}]}}],
        "accessors":[
          {{"bufferView":{pos},"componentType":5126,"count":4,"type":"VEC3","min":[0,0,0],"max":[1,1,0],
            "sparse":{{"count":2,"indices":{{"bufferView":{pos_i},"componentType":5123}},"values":{{"bufferView":{pos_v}}}}}}},
          {{"bufferView":{nrm},"componentType":5126,"count":4,"type":"VEC3",
            "sparse":{{"count":2,"indices":{{"bufferView":{nrm_i},"componentType":5121}},"values":{{"bufferView":{nrm_v}}}}}}},
          {{"bufferView":{uv},"componentType":5126,"count":4,"type":"VEC2",
            "sparse":{{"count":2,"indices":{{"bufferView":{uv_i},"componentType":5125}},"values":{{"bufferView":{uv_v}}}}}}},
          {{"bufferView":{idx},"componentType":5125,"count":6,"type":"SCALAR",
            "sparse":{{"count":3,"indices":{{"bufferView":{idx_i},"componentType":5121}},"values":{{"bufferView":{idx_v}}}}}}}
        ]"#
    ))
}

/// The quad with TEXCOORD_0 = xy, `material` as the material and `textures_images` as the
/// remaining top-level members.
fn textured_quad(extensions: &str, material: &str, textures_images: &str) -> String {
    let mut bin = Bin::default();
    let (pos, idx) = bin.quad();
    let uv = bin.view(
        &f32s(&[0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 1.0, 1.0]),
        r#","target":34962"#,
    );
    bin.document(&format!(
        r#"{extensions}{ONE_NODE},
        "meshes":[{{"primitives":[{{"attributes":{{"POSITION":0,"TEXCOORD_0":1}},"indices":2,"material":0}}]}}],
        "accessors":[
          {{"bufferView":{pos},"componentType":5126,"count":4,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}},
          {{"bufferView":{uv},"componentType":5126,"count":4,"type":"VEC2"}},
          {{"bufferView":{idx},"componentType":5123,"count":6,"type":"SCALAR"}}
        ],
        "materials":[{material}],{textures_images}"#
    ))
}

/// The texels of the WebP texture: red, green / blue, white.
const WEBP_TEXELS: [[u8; 4]; 4] = [
    [255, 0, 0, 255],
    [0, 255, 0, 255],
    [0, 0, 255, 255],
    [255, 255, 255, 255],
];

/// A texture whose only image is a lossless WebP, given by EXT_texture_webp.
fn texture_webp() -> String {
    let mut webp = Vec::new();
    image::codecs::webp::WebPEncoder::new_lossless(&mut webp)
        .encode(
            WEBP_TEXELS.as_flattened(),
            2,
            2,
            image::ExtendedColorType::Rgba8,
        )
        .expect("WebP encodes");
    let b64 = base64::engine::general_purpose::STANDARD.encode(&webp);
    textured_quad(
        r#""extensionsUsed":["EXT_texture_webp"],"extensionsRequired":["EXT_texture_webp"],"#,
        r#"{"name":"Webp","pbrMetallicRoughness":{"baseColorTexture":{"index":0},"metallicFactor":0}}"#,
        &format!(
            r#""samplers":[{{"magFilter":9728,"minFilter":9728}}],
            "textures":[{{"sampler":0,"extensions":{{"EXT_texture_webp":{{"source":0}}}}}}],
            "images":[{{"mimeType":"image/webp","uri":"data:image/webp;base64,{b64}"}}]"#
        ),
    )
}

/// A minimal KTX2 file: a 4×4 UASTC texture with one level of zeros (never decoded here).
fn tiny_ktx2() -> Vec<u8> {
    let dfd_blocks = {
        let mut b = Vec::new();
        // Basic data format descriptor: KHR_DF_MODEL_UASTC, one 128-bit sample.
        b.extend(u32s(&[0]));
        b.extend(u16s(&[2, 24 + 16]));
        b.extend([166u8, 1, 2, 0]); // model UASTC, primaries BT709, transfer sRGB, flags
        b.extend([3u8, 3, 0, 0]); // texel block 4×4×1×1 (each minus one)
        b.extend([16u8, 0, 0, 0, 0, 0, 0, 0]); // 16 bytes per block
        b.extend(u16s(&[0, 127])); // sample: bit offset 0, length 128 - 1, channel RGB
        b.extend([0u8, 0, 0, 0]); // sample position
        b.extend(u32s(&[0, u32::MAX])); // lower, upper
        b
    };
    let mut dfd = u32s(&[4 + dfd_blocks.len() as u32]);
    dfd.extend(&dfd_blocks);
    let header_len = 12 + 13 * 4 + 2 * 8;
    let level_index_len = 3 * 8;
    let dfd_offset = header_len + level_index_len;
    let level_offset = (dfd_offset + dfd.len()).div_ceil(16) * 16;
    let level = [0u8; 16];
    let mut out = vec![
        0xAB, b'K', b'T', b'X', b' ', b'2', b'0', 0xBB, b'\r', b'\n', 0x1A, b'\n',
    ];
    // vkFormat, typeSize, width, height, depth, layers, faces, levels, supercompression.
    out.extend(u32s(&[0, 1, 4, 4, 0, 0, 1, 1, 0]));
    out.extend(u32s(&[dfd_offset as u32, dfd.len() as u32, 0, 0]));
    out.extend([0u8; 16]); // no supercompression global data
    out.extend((level_offset as u64).to_le_bytes());
    out.extend((level.len() as u64).to_le_bytes());
    out.extend((level.len() as u64).to_le_bytes());
    out.extend(&dfd);
    out.resize(level_offset, 0);
    out.extend(level);
    out
}

/// A texture whose only image is KTX2 (KHR_texture_basisu): the material keeps its factors.
fn texture_basisu() -> String {
    let b64 = base64::engine::general_purpose::STANDARD.encode(tiny_ktx2());
    textured_quad(
        r#""extensionsUsed":["KHR_texture_basisu"],"extensionsRequired":["KHR_texture_basisu"],"#,
        r#"{"name":"Basisu","pbrMetallicRoughness":{"baseColorFactor":[0.25,0.5,0.75,1],"baseColorTexture":{"index":0},"metallicFactor":0}}"#,
        &format!(
            r#""textures":[{{"extensions":{{"KHR_texture_basisu":{{"source":0}}}}}}],
            "images":[{{"mimeType":"image/ktx2","uri":"data:image/ktx2;base64,{b64}"}}]"#
        ),
    )
}

/// Every integer property (indices, counts, enums) written with a fraction part, `4.0`.
fn integer_floats() -> String {
    let mut bin = Bin {
        floats: true,
        ..Bin::default()
    };
    bin.view(
        &f32s(&QUAD.concat()),
        r#","byteStride":12.0,"target":34962.0"#,
    );
    bin.view(&u16s(&[0, 1, 2, 2, 1, 3]), r#","target":34963.0"#);
    bin.document(
        r#""scene":0.0,"scenes":[{"nodes":[0.0]}],
        "nodes":[{"children":[1.0]},{"mesh":0.0}],
        "meshes":[{"primitives":[{"attributes":{"POSITION":0.0},"indices":1.0,"material":0.0,"mode":4.0}]}],
        "materials":[{"name":"Floats","pbrMetallicRoughness":{"baseColorFactor":[0.5,0.5,0.5,1.0]}}],
        "accessors":[
          {"bufferView":0.0,"byteOffset":0.0,"componentType":5126.0,"count":4.0,"type":"VEC3","min":[0,0,0],"max":[1,1,0]},
          {"bufferView":1.0,"componentType":5123.0,"count":6.0,"type":"SCALAR"}
        ]"#,
    )
}

/// An animation with a KHR_animation_pointer channel (no target node) beside a node channel.
fn animation_pointer() -> String {
    let mut bin = Bin::default();
    let (pos, idx) = bin.quad();
    let times = bin.view(&f32s(&[0.0, 1.0]), "");
    let colours = bin.view(&f32s(&[1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 1.0]), "");
    let moves = bin.view(&f32s(&[0.0, 0.0, 0.0, 0.0, 0.0, 1.0]), "");
    bin.document(&format!(
        r#""extensionsUsed":["KHR_animation_pointer"],{ONE_NODE},
        "meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}},"indices":1,"material":0}}]}}],
        "materials":[{{"name":"Animated","pbrMetallicRoughness":{{"baseColorFactor":[1,0,0,1]}}}}],
        "accessors":[
          {{"bufferView":{pos},"componentType":5126,"count":4,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}},
          {{"bufferView":{idx},"componentType":5123,"count":6,"type":"SCALAR"}},
          {{"bufferView":{times},"componentType":5126,"count":2,"type":"SCALAR","min":[0],"max":[1]}},
          {{"bufferView":{colours},"componentType":5126,"count":2,"type":"VEC4"}},
          {{"bufferView":{moves},"componentType":5126,"count":2,"type":"VEC3"}}
        ],
        "animations":[{{"name":"Fade",
          "samplers":[{{"input":2,"output":3}},{{"input":2,"output":4}}],
          "channels":[
            {{"sampler":0,"target":{{"path":"pointer","extensions":{{"KHR_animation_pointer":{{"pointer":"/materials/0/pbrMetallicRoughness/baseColorFactor"}}}}}}}},
            {{"sampler":1,"target":{{"node":0,"path":"translation"}}}}
          ]}}]"#
    ))
}

/// A KHR_lights_punctual light of a type the extension does not define, beside a point light.
fn unknown_light_type() -> String {
    let mut bin = Bin::default();
    let (pos, idx) = bin.quad();
    bin.document(&format!(
        r#""extensionsUsed":["KHR_lights_punctual"],
        "extensions":{{"KHR_lights_punctual":{{"lights":[
          {{"name":"Panel","type":"area","intensity":3}},
          {{"name":"Bulb","type":"point","color":[1,0.5,0.25],"intensity":4}}
        ]}}}},
        "scene":0,"scenes":[{{"nodes":[0,1,2]}}],
        "nodes":[
          {{"mesh":0}},
          {{"name":"PanelNode","translation":[0,0,2],"extensions":{{"KHR_lights_punctual":{{"light":0}}}}}},
          {{"name":"BulbNode","translation":[0.5,0.5,1],"extensions":{{"KHR_lights_punctual":{{"light":1}}}}}}
        ],
        "meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}},"indices":1}}]}}],
        "accessors":[
          {{"bufferView":{pos},"componentType":5126,"count":4,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}},
          {{"bufferView":{idx},"componentType":5123,"count":6,"type":"SCALAR"}}
        ]"#
    ))
}

/// The quads of [`mesh_quantization`]: position component type, normalized, the integer a
/// coordinate of 1 is written as, and the object-space value it decodes to.
const QUANTIZED_QUADS: [(u32, bool, i32, f32); 4] = [
    (5123, false, 2, 2.0),      // UNSIGNED_SHORT
    (5122, true, -32767, -1.0), // normalized SHORT
    (5120, false, -3, -3.0),    // BYTE
    (5121, true, 255, 1.0),     // normalized UNSIGNED_BYTE
];

/// `v` as a little-endian component of glTF type `component_type`.
fn component_bytes(component_type: u32, v: i32) -> Vec<u8> {
    match component_type {
        5120 => (v as i8).to_le_bytes().to_vec(),
        5121 => (v as u8).to_le_bytes().to_vec(),
        5122 => (v as i16).to_le_bytes().to_vec(),
        5123 => (v as u16).to_le_bytes().to_vec(),
        _ => unreachable!("not a small integer type"),
    }
}

/// KHR_mesh_quantization as gltfpack writes it: four quads, each with other integer vertex
/// attribute types, normalized and not (positions per [`QUANTIZED_QUADS`]), one mesh placed by
/// a node whose scale dequantizes the first quad to the unit square.
fn mesh_quantization() -> String {
    let mut bin = Bin::default();
    let mut accessors = Vec::new();
    let mut primitives = Vec::new();
    let mut tangent_accessors = Vec::new();
    // Normals +Z: (component type, normalized, z); texcoords (1, 1) but (0, 0) at vertex 0:
    // (component type, normalized, the value of 1).
    let normals = [
        (5120, true, 127),
        (5122, true, 32767),
        (5120, true, 127),
        (5126, false, 1),
    ];
    let texcoords = [
        (5123, true, 65535),
        (5121, false, 1),
        (5120, true, 127),
        (5122, false, 1),
    ];
    // Tangents (1, 0, 0, 1): (component type, the value of 1).
    let tangents = [(5120, 127), (5122, 32767), (5126, 1), (5120, 127)];
    for (q, &(ptype, pnorm, one, _)) in QUANTIZED_QUADS.iter().enumerate() {
        let raw: Vec<[i32; 3]> = QUAD.iter().map(|p| p.map(|c| c as i32 * one)).collect();
        let elements: Vec<Vec<u8>> = raw
            .iter()
            .map(|p| p.iter().flat_map(|&c| component_bytes(ptype, c)).collect())
            .collect();
        let stride = elements[0].len().div_ceil(4) * 4;
        let refs: Vec<&[u8]> = elements.iter().map(Vec::as_slice).collect();
        let pview = bin.view(
            &strided(&refs, stride),
            &format!(r#","byteStride":{stride},"target":34962"#),
        );
        let min: Vec<i32> = (0..3)
            .map(|k| raw.iter().map(|p| p[k]).min().unwrap())
            .collect();
        let max: Vec<i32> = (0..3)
            .map(|k| raw.iter().map(|p| p[k]).max().unwrap())
            .collect();
        accessors.push(format!(
            r#"{{"bufferView":{pview},"componentType":{ptype},"normalized":{pnorm},"count":4,"type":"VEC3","min":{min:?},"max":{max:?}}}"#
        ));

        let (ntype, nnorm, z) = normals[q];
        let normal = if ntype == 5126 {
            f32s(&[0.0, 0.0, 1.0])
        } else {
            [0, 0, z]
                .iter()
                .flat_map(|&c| component_bytes(ntype, c))
                .collect()
        };
        let nstride = normal.len().div_ceil(4) * 4;
        let nview = bin.view(
            &strided(&[normal.as_slice(); 4], nstride),
            &format!(r#","byteStride":{nstride},"target":34962"#),
        );
        accessors.push(format!(
            r#"{{"bufferView":{nview},"componentType":{ntype},"normalized":{nnorm},"count":4,"type":"VEC3"}}"#
        ));

        let (gtype, g1) = tangents[q];
        let tangent: Vec<u8> = if gtype == 5126 {
            f32s(&[1.0, 0.0, 0.0, 1.0])
        } else {
            [g1, 0, 0, g1]
                .iter()
                .flat_map(|&c| component_bytes(gtype, c))
                .collect()
        };
        let gview = bin.view(&tangent.repeat(4), r#","target":34962"#);
        let gnorm = gtype != 5126;
        tangent_accessors.push(format!(
            r#"{{"bufferView":{gview},"componentType":{gtype},"normalized":{gnorm},"count":4,"type":"VEC4"}}"#
        ));

        let (ttype, tnorm, t1) = texcoords[q];
        let uv: Vec<u8> = [t1, t1]
            .iter()
            .flat_map(|&c| component_bytes(ttype, c))
            .collect();
        let zero = vec![0u8; uv.len()];
        let tstride = uv.len().div_ceil(4) * 4;
        let tview = bin.view(
            &strided(&[zero.as_slice(), &uv, &uv, &uv], tstride),
            &format!(r#","byteStride":{tstride},"target":34962"#),
        );
        accessors.push(format!(
            r#"{{"bufferView":{tview},"componentType":{ttype},"normalized":{tnorm},"count":4,"type":"VEC2"}}"#
        ));
        primitives.push(format!(
            r#"{{"attributes":{{"POSITION":{},"NORMAL":{},"TEXCOORD_0":{},"TANGENT":{}}},"indices":12}}"#,
            3 * q,
            3 * q + 1,
            3 * q + 2,
            13 + q
        ));
    }
    let idx = bin.view(&[0, 1, 2, 2, 1, 3], r#","target":34963"#);
    accessors.push(format!(
        r#"{{"bufferView":{idx},"componentType":5121,"count":6,"type":"SCALAR"}}"#
    ));
    accessors.extend(tangent_accessors);
    bin.document(&format!(
        r#""extensionsUsed":["KHR_mesh_quantization"],"extensionsRequired":["KHR_mesh_quantization"],
        "scene":0,"scenes":[{{"nodes":[0]}}],"nodes":[{{"mesh":0,"scale":[0.5,0.5,0.5]}}],
        "meshes":[{{"name":"Quantized","primitives":[{}]}}],
        "accessors":[{}]"#,
        primitives.join(","),
        accessors.join(",")
    ))
}

/// The object-space positions each quad of [`mesh_quantization`] decodes to.
fn expected_quantized_positions() -> Vec<[f32; 3]> {
    QUANTIZED_QUADS
        .iter()
        .flat_map(|&(_, _, _, s)| QUAD.map(|p| p.map(|c| s * c)))
        .collect()
}

/// A buffer behind an `https:` URI, which the loader does not fetch.
fn scheme_uri() -> String {
    let text = format!(
        r#"{{"asset":{{"version":"2.0","generator":"restir tests/gltf_conformance.rs"}},
        "buffers":[{{"byteLength":36,"uri":"https://example.com/triangle.bin"}}],
        "bufferViews":[{{"buffer":0,"byteLength":36}}],{ONE_NODE},
        "meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}}}}]}}],
        "accessors":[{{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}}]}}"#
    );
    let value: gltf::json::Value = gltf::json::deserialize::from_str(&text).expect("JSON");
    gltf::json::serialize::to_string_pretty(&value).expect("serialises") + "\n"
}

/// Every checked-in file with its generator.
fn cases() -> Vec<(&'static str, String)> {
    vec![
        ("sparse_without_buffer_view", sparse_without_buffer_view()),
        ("sparse_substitution", sparse_substitution()),
        ("texture_webp", texture_webp()),
        ("texture_basisu", texture_basisu()),
        ("integer_floats", integer_floats()),
        ("animation_pointer", animation_pointer()),
        ("unknown_light_type", unknown_light_type()),
        ("mesh_quantization", mesh_quantization()),
        ("scheme_uri", scheme_uri()),
    ]
}

fn path_of(name: &str) -> PathBuf {
    dir().join(format!("{name}.gltf"))
}

/// Loads a checked-in case, failing with the loader's message.
fn load(name: &str) -> Scene {
    scene::load(&path_of(name)).unwrap_or_else(|e| panic!("{name}: expected it to load: {e}"))
}

/// Renders `scene` at 8×6 pixels, 4 samples per pixel, lit by a point light at the framing
/// camera, and checks that every pixel is finite and that some pixel saw light.
fn renders_without_nan(name: &str, mut scene: Scene) {
    let camera = scene::select_camera(&scene.cameras, None, &scene.bounds()).expect("camera");
    scene.lights.push(PunctualLight {
        name: "test light".to_string(),
        kind: PunctualKind::Point,
        intensity: Vec3::splat(10.0),
        position: camera.world_from_camera.transform_point3(Vec3::ZERO),
        direction: Vec3::NEG_Z,
        range: None,
    });
    let world = World::new(scene).unwrap_or_else(|e| panic!("{name}: world: {e}"));
    let settings = RenderSettings {
        width: 8,
        height: 6,
        budget: Budget::Samples(4),
        seed: 7,
        threads: 1,
        camera,
        aovs: AovSet::EMPTY,
        integrator: IntegratorSettings::default(),
        sampler: Default::default(),
    };
    let out = integrators::render(&world, &settings, &mut |_| true)
        .unwrap_or_else(|e| panic!("{name}: render: {e}"));
    let rgb = out.image.rgb().expect("RGB");
    assert!(
        rgb.iter().flatten().all(|v| v.is_finite()),
        "{name}: expected finite pixels, saw {rgb:?}"
    );
    assert_eq!(
        out.stats.rejected_samples, 0,
        "{name}: NaN or infinite samples"
    );
    assert!(
        rgb.iter().flatten().any(|&v| v > 0.0),
        "{name}: expected some lit pixel, saw a black image"
    );
}

fn assert_close3(seen: &[Vec3], want: &[[f32; 3]], what: &str) {
    assert_eq!(
        seen.len(),
        want.len(),
        "{what}: expected {want:?}, saw {seen:?}"
    );
    for (s, w) in seen.iter().zip(want) {
        assert!(
            (*s - Vec3::from_array(*w)).length() < 1e-6,
            "{what}: expected {want:?}, saw {seen:?}"
        );
    }
}

fn assert_close2(seen: &[Vec2], want: &[[f32; 2]], what: &str) {
    assert_eq!(
        seen.len(),
        want.len(),
        "{what}: expected {want:?}, saw {seen:?}"
    );
    for (s, w) in seen.iter().zip(want) {
        assert!(
            (*s - Vec2::from_array(*w)).length() < 1e-6,
            "{what}: expected {want:?}, saw {seen:?}"
        );
    }
}

/// The quad's vertices, normals (+Z), uvs (xy) and two triangles.
fn assert_unit_quad(name: &str, s: &Scene) {
    assert_eq!((s.meshes.len(), s.instances.len()), (1, 1), "{name}");
    let m = &s.meshes[0];
    assert_close3(&m.positions, &QUAD, &format!("{name} positions"));
    assert_close3(
        m.normals.as_deref().expect("normals"),
        &[[0.0, 0.0, 1.0]; 4],
        &format!("{name} normals"),
    );
    assert_close2(
        m.uvs[0].as_deref().expect("uvs"),
        &[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]],
        &format!("{name} uvs"),
    );
    assert_eq!(m.indices, QUAD_TRIANGLES, "{name} triangles");
}

#[test]
fn checked_in_files_match_their_generator() {
    // With RESTIR_UPDATE_CONFORMANCE set, the files are rewritten from their generator instead.
    let update = std::env::var_os("RESTIR_UPDATE_CONFORMANCE").is_some();
    if update {
        std::fs::create_dir_all(dir()).expect("folder");
    }
    for (name, text) in cases() {
        let path = path_of(name);
        if update {
            std::fs::write(&path, &text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            continue;
        }
        let file = std::fs::read_to_string(&path).unwrap_or_default();
        assert!(
            file == text,
            "{} differs from its generator (rewrite the files with \
             `RESTIR_UPDATE_CONFORMANCE=1 cargo test --release --test gltf_conformance checked_in`)",
            path.display()
        );
    }
}

#[test]
fn accessors_without_buffer_view_are_zeros_with_sparse_values() {
    let s = load("sparse_without_buffer_view");
    assert_unit_quad("sparse_without_buffer_view", &s);
    assert_close2(
        s.meshes[0].uvs[1].as_deref().expect("TEXCOORD_1"),
        &[[0.0, 0.0]; 4],
        "TEXCOORD_1 without buffer view or sparse values",
    );
    assert_eq!(
        s.meshes[0].tangents.as_deref(),
        Some(&[Vec4::new(1.0, 0.0, 0.0, 1.0); 4][..]),
        "sparse tangents"
    );
    assert!(s.warnings.is_empty(), "{:?}", s.warnings);
    renders_without_nan("sparse_without_buffer_view", s);
}

#[test]
fn sparse_values_replace_buffer_view_elements() {
    let s = load("sparse_substitution");
    assert_unit_quad("sparse_substitution", &s);
    assert!(s.warnings.is_empty(), "{:?}", s.warnings);
    renders_without_nan("sparse_substitution", s);
}

#[test]
fn webp_texture_given_only_by_ext_texture_webp_is_decoded() {
    let s = load("texture_webp");
    assert_eq!(s.textures.len(), 1);
    let t = &s.textures[0];
    assert_eq!((t.width, t.height), (2, 2));
    let want: Vec<Vec4> = WEBP_TEXELS
        .iter()
        .map(|p| Vec4::from_array(p.map(|c| c as f32 / 255.0)))
        .collect();
    assert_eq!(t.texels, want, "lossless WebP texels");
    let bc = s.materials[0]
        .base_color_texture
        .as_ref()
        .expect("base colour texture");
    assert_eq!((bc.texture, bc.tex_coord), (0, 0));
    assert!(s.warnings.is_empty(), "{:?}", s.warnings);
    renders_without_nan("texture_webp", s);
}

#[test]
fn ktx2_only_texture_falls_back_to_the_factors_with_one_warning() {
    let s = load("texture_basisu");
    assert!(s.textures.is_empty(), "no texture is loaded");
    let m = &s.materials[0];
    assert_eq!(m.name, "Basisu");
    assert!(m.base_color_texture.is_none(), "the slot is empty");
    assert_eq!(m.base_color, Vec4::new(0.25, 0.5, 0.75, 1.0));
    assert_eq!(s.meshes[0].indices, QUAD_TRIANGLES);
    assert_eq!(
        s.warnings,
        vec![
            "texture 0: its only image is KTX2 (KHR_texture_basisu), which is not supported; \
             materials using it fall back to their factors"
                .to_string()
        ]
    );
    renders_without_nan("texture_basisu", s);
}

#[test]
fn integer_properties_written_as_floats_are_read() {
    let s = load("integer_floats");
    assert_eq!((s.meshes.len(), s.instances.len()), (1, 1));
    let m = &s.meshes[0];
    assert_close3(&m.positions, &QUAD, "positions");
    assert_eq!(m.indices, QUAD_TRIANGLES);
    assert_eq!(m.material_of_triangle, vec![0, 0]);
    assert_eq!(s.materials[0].name, "Floats");
    assert_eq!(s.materials[0].base_color, Vec4::new(0.5, 0.5, 0.5, 1.0));
    assert_eq!(
        s.instances[0].name, "node1",
        "the child node places the mesh"
    );
    assert!(s.warnings.is_empty(), "{:?}", s.warnings);
    renders_without_nan("integer_floats", s);
}

#[test]
fn animation_pointer_channels_are_ignored_with_a_warning() {
    let s = load("animation_pointer");
    assert_eq!(s.meshes[0].indices, QUAD_TRIANGLES);
    assert_eq!(s.materials[0].base_color, Vec4::new(1.0, 0.0, 0.0, 1.0));
    assert!(
        s.warnings.iter().any(|w| w
            == "animation 0: 1 channel without a target node or with an unknown target path \
                (KHR_animation_pointer) ignored; animations are not applied"),
        "{:?}",
        s.warnings
    );
    renders_without_nan("animation_pointer", s);
}

#[test]
fn unknown_light_type_is_skipped_with_a_warning() {
    let s = load("unknown_light_type");
    assert_eq!(s.lights.len(), 1, "only the point light is placed");
    let l = &s.lights[0];
    assert_eq!((l.name.as_str(), l.kind), ("Bulb", PunctualKind::Point));
    assert!((l.intensity - Vec3::new(4.0, 2.0, 1.0)).length() < 1e-6);
    assert!((l.position - Vec3::new(0.5, 0.5, 1.0)).length() < 1e-6);
    assert_eq!(
        s.warnings,
        vec!["light 0 \"Panel\": type \"area\" is not supported; skipped".to_string()]
    );
    renders_without_nan("unknown_light_type", s);
}

#[test]
fn quantized_vertex_attributes_are_dequantized() {
    let s = load("mesh_quantization");
    assert_eq!((s.meshes.len(), s.instances.len()), (1, 1));
    let m = &s.meshes[0];
    assert_close3(&m.positions, &expected_quantized_positions(), "positions");
    assert_close3(
        m.normals.as_deref().expect("normals"),
        &[[0.0, 0.0, 1.0]; 16],
        "normals",
    );
    // uv (0, 0) then three times: (1, 1) normalized USHORT, (1, 1) UBYTE, (1, 1) normalized
    // BYTE, (1, 1) SHORT.
    let uv: Vec<[f32; 2]> = (0..16)
        .map(|v| if v % 4 == 0 { [0.0, 0.0] } else { [1.0, 1.0] })
        .collect();
    assert_close2(m.uvs[0].as_deref().expect("uvs"), &uv, "uvs");
    let tangents = m.tangents.as_deref().expect("tangents");
    assert!(
        tangents
            .iter()
            .all(|t| (*t - Vec4::new(1.0, 0.0, 0.0, 1.0)).length() < 1e-6),
        "tangents: expected (1, 0, 0, 1), saw {tangents:?}"
    );
    let tris: Vec<[u32; 3]> = (0..4)
        .flat_map(|q| QUAD_TRIANGLES.map(|t| t.map(|v| v + 4 * q)))
        .collect();
    assert_eq!(m.indices, tris);
    let world = s.instances[0]
        .world_from_object
        .transform_point3(Vec3::new(2.0, 2.0, 0.0));
    assert!(
        (world - Vec3::new(1.0, 1.0, 0.0)).length() < 1e-6,
        "{world}"
    );
    assert!(s.warnings.is_empty(), "{:?}", s.warnings);
    renders_without_nan("mesh_quantization", s);
}

#[test]
fn quantized_attributes_without_the_extension_are_refused() {
    let text = mesh_quantization()
        .replace("\"KHR_mesh_quantization\"", "\"KHR_unused\"")
        .replace("\"extensionsRequired\"", "\"extensionsUnused\"");
    let e = scene::load_from_slice(text.as_bytes(), None, "noquant.gltf").unwrap_err();
    assert_eq!(
        e.to_string(),
        "noquant.gltf: accessor 0 (POSITION of mesh \"Quantized\" primitive 0) is VEC3 of \
         UNSIGNED_SHORT; expected VEC3 of FLOAT (integer types need KHR_mesh_quantization, \
         which the file does not use)"
    );
}

#[test]
fn external_uri_with_a_scheme_is_an_error() {
    let path = path_of("scheme_uri");
    let e = scene::load(&path).expect_err("https: buffers are not fetched");
    assert!(matches!(e, scene::LoadError::Unsupported { .. }), "{e:?}");
    assert_eq!(
        e.to_string(),
        format!(
            "{}: buffer 0: external URIs with a scheme are not supported: \
             https://example.com/triangle.bin (only relative file paths and data: URIs are)",
            path.display()
        )
    );
}

/// Every digit outside the `data:` payloads of every case, set to 0, 1 and 9 in turn (indices,
/// counts, offsets and enums out of range or repaired into another meaning), and every
/// truncation, loads or fails with an error: never a panic.
#[test]
fn edited_files_never_panic() {
    let mut variants = 0usize;
    let mut panics = Vec::new();
    for (name, text) in cases() {
        let bytes = text.into_bytes();
        let mut in_payload = vec![false; bytes.len()];
        let mut at = 0;
        while let Some(start) = text_find(&bytes[at..], b"\"data:").map(|i| at + i) {
            let end = text_find(&bytes[start + 1..], b"\"").map_or(bytes.len(), |i| start + 1 + i);
            in_payload[start..end].iter_mut().for_each(|p| *p = true);
            at = end;
        }
        let mut edited: Vec<Vec<u8>> = (0..bytes.len()).map(|n| bytes[..n].to_vec()).collect();
        for (i, &b) in bytes.iter().enumerate() {
            if b.is_ascii_digit() && !in_payload[i] {
                for d in [b'0', b'1', b'9'] {
                    if d != b {
                        let mut v = bytes.clone();
                        v[i] = d;
                        edited.push(v);
                    }
                }
            }
        }
        for (k, v) in edited.iter().enumerate() {
            variants += 1;
            let r = std::panic::catch_unwind(|| {
                let _ = scene::load_from_slice(v, None, name);
            });
            if r.is_err() {
                panics.push(format!("{name} variant {k}"));
            }
        }
    }
    assert!(
        panics.is_empty(),
        "expected no panics over {variants} variants, saw {} (first: {:?})",
        panics.len(),
        &panics[..panics.len().min(10)]
    );
}

/// The position of `needle` in `haystack`.
fn text_find(haystack: &[u8], needle: &[u8]) -> Option<usize> {
    haystack.windows(needle.len()).position(|w| w == needle)
}
