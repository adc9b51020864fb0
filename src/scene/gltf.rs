//! The glTF 2.0 loader: `.gltf` (with external or `data:` buffers and images) and `.glb`.
//!
//! The JSON is parsed and validated by the `gltf` crate; everything that touches bytes (the GLB
//! container, buffers, accessors, images) is read here, after checking every range, stride,
//! component type, count and index, so that hostile files give an error naming the file and the
//! problem instead of a panic or a huge allocation.
//!
//! What becomes of a glTF file:
//! - Each glTF mesh used by a node of the scene becomes one [`Mesh`]: its primitives are merged,
//!   with a material per triangle. Modes `TRIANGLES`, `TRIANGLE_STRIP` and `TRIANGLE_FAN` are
//!   read (strips and fans are converted to triangles); points and lines are skipped with a
//!   warning.
//! - Zero-area triangles are dropped (one warning per mesh), unless their material is emissive:
//!   an emitter with no area cannot be sampled, so that is an error.
//! - If some primitives of a mesh have normals and others do not, the ones without get flat
//!   normals (their triangles are unwelded so each corner carries its face normal). If no
//!   primitive has normals, the mesh has none and the renderer shades with geometric normals.
//!   Tangents are kept only when every primitive has them (otherwise they are dropped for the
//!   whole mesh, with a warning). A `TEXCOORD_n` set missing from some primitives is filled
//!   with (0, 0).
//! - Each node with a mesh is an [`Instance`] with the node's global transform; a mesh used by
//!   several nodes is one [`Mesh`] with several instances.
//! - Perspective cameras become [`Camera`]s (scale removed from the node transform);
//!   orthographic ones are skipped with a warning.
//! - KHR_lights_punctual lights become [`PunctualLight`]s.
//! - Materials keep their glTF order; a primitive without a material gets the glTF default
//!   material, appended once at the end of [`Scene::materials`] when needed. Occlusion textures
//!   are not used by a path tracer and are not loaded; `alphaMode` other than `OPAQUE` is
//!   rendered opaque, with a warning.
//! - Textures keep their glTF order ([`TextureRef::texture`] is the glTF texture index); their
//!   PNG/JPEG images are decoded to RGBA in [0, 1] (16-bit PNGs keep their precision), at most
//!   [`MAX_TEXTURE_SIDE`] texels per side and [`MAX_TEXTURE_TEXELS`] texels in all.
//! - Skins and morph targets are not applied (the mesh is drawn in its base pose), with a warning.

use std::cell::{OnceCell, RefCell};
use std::collections::HashMap;
use std::io::{Cursor, Read};
use std::path::{Path, PathBuf};

use base64::Engine as _;
use glam::{Affine2, Affine3A, Mat2, Mat4, Quat, Vec2, Vec3, Vec4};
use gltf::accessor::{DataType, Dimensions};
use gltf::mesh::Mode;

use super::{Camera, Instance, Mesh, PunctualKind, PunctualLight, Scene};
use crate::materials::{Material, Texture, TextureRef, WrapMode};

/// Largest accepted texture width or height, in texels.
pub const MAX_TEXTURE_SIDE: u32 = 32768;

/// Largest accepted number of texels in one texture (2^28: 4 GiB of RGBA `f32`).
pub const MAX_TEXTURE_TEXELS: u64 = 1 << 28;

/// Extensions this loader understands; a file that requires any other one is refused.
pub const SUPPORTED_EXTENSIONS: &[&str] = &[
    "KHR_lights_punctual",
    "KHR_materials_emissive_strength",
    "KHR_materials_specular",
    "KHR_texture_transform",
];

/// Why a glTF file could not be loaded. Every variant displays as one line,
/// `<file>: <problem>`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum LoadError {
    /// The file itself, or a file it refers to, could not be read.
    #[error("{file}: {problem}")]
    Io {
        /// The scene file (as given by the caller).
        file: String,
        /// What failed.
        problem: String,
    },
    /// The GLB container is malformed (bad magic, version or chunk lengths, truncation).
    #[error("{file}: {problem}")]
    Container {
        /// The scene file.
        file: String,
        /// What is wrong.
        problem: String,
    },
    /// The JSON does not parse, or does not validate against glTF 2.0.
    #[error("{file}: {problem}")]
    Json {
        /// The scene file.
        file: String,
        /// What is wrong.
        problem: String,
    },
    /// The file requires a feature this loader does not support.
    #[error("{file}: {problem}")]
    Unsupported {
        /// The scene file.
        file: String,
        /// What is missing.
        problem: String,
    },
    /// Buffers, accessors, geometry, transforms or material values are invalid.
    #[error("{file}: {problem}")]
    Data {
        /// The scene file.
        file: String,
        /// What is wrong.
        problem: String,
    },
    /// An image could not be found, decoded, or is too large.
    #[error("{file}: {problem}")]
    Image {
        /// The scene file.
        file: String,
        /// What is wrong.
        problem: String,
    },
}

impl LoadError {
    /// The scene file the error is about.
    pub fn file(&self) -> &str {
        match self {
            LoadError::Io { file, .. }
            | LoadError::Container { file, .. }
            | LoadError::Json { file, .. }
            | LoadError::Unsupported { file, .. }
            | LoadError::Data { file, .. }
            | LoadError::Image { file, .. } => file,
        }
    }

    /// The problem, without the file name.
    pub fn problem(&self) -> &str {
        match self {
            LoadError::Io { problem, .. }
            | LoadError::Container { problem, .. }
            | LoadError::Json { problem, .. }
            | LoadError::Unsupported { problem, .. }
            | LoadError::Data { problem, .. }
            | LoadError::Image { problem, .. } => problem,
        }
    }
}

/// The kind of a problem found inside the loader, before the file label is attached.
#[derive(Clone, Copy, Debug)]
enum Kind {
    Io,
    Container,
    Json,
    Unsupported,
    Data,
    Image,
}

/// A problem without the file label.
#[derive(Debug)]
struct Problem {
    kind: Kind,
    text: String,
}

type Res<T> = Result<T, Problem>;

fn problem(kind: Kind, text: impl Into<String>) -> Problem {
    Problem {
        kind,
        text: text.into(),
    }
}

fn data_err(text: impl Into<String>) -> Problem {
    problem(Kind::Data, text)
}

impl Problem {
    fn into_error(self, file: &str) -> LoadError {
        let file = file.to_string();
        let problem = self.text;
        match self.kind {
            Kind::Io => LoadError::Io { file, problem },
            Kind::Container => LoadError::Container { file, problem },
            Kind::Json => LoadError::Json { file, problem },
            Kind::Unsupported => LoadError::Unsupported { file, problem },
            Kind::Data => LoadError::Data { file, problem },
            Kind::Image => LoadError::Image { file, problem },
        }
    }
}

/// An `io::Error` as one short line ("No such file or directory", without "(os error 2)").
fn io_text(e: &std::io::Error) -> String {
    let s = e.to_string();
    match s.find(" (os error") {
        Some(i) => s[..i].to_string(),
        None => s,
    }
}

/// Loads a `.gltf` or `.glb` file. External buffers and images are resolved relative to the
/// file's folder. Errors name the file as given in `path`.
pub fn load(path: &Path) -> Result<Scene, LoadError> {
    let label = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|e| LoadError::Io {
        file: label.clone(),
        problem: format!("cannot read the file: {}", io_text(&e)),
    })?;
    let base_dir = path.parent().map(|p| {
        if p.as_os_str().is_empty() {
            PathBuf::from(".")
        } else {
            p.to_path_buf()
        }
    });
    load_from_slice(&bytes, base_dir.as_deref(), &label)
}

/// Loads a glTF scene held in memory (JSON or GLB bytes). External URIs resolve against
/// `base_dir`; with `None` they are an error. `label` names the scene in errors and warnings.
pub fn load_from_slice(
    bytes: &[u8],
    base_dir: Option<&Path>,
    label: &str,
) -> Result<Scene, LoadError> {
    Loader::load(bytes, base_dir).map_err(|p| p.into_error(label))
}

/// The GLB container split into its chunks.
struct Glb<'a> {
    json: &'a [u8],
    bin: Option<&'a [u8]>,
}

fn read_u32(bytes: &[u8], at: usize) -> Option<u32> {
    let b = bytes.get(at..at.checked_add(4)?)?;
    Some(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
}

/// Splits a GLB file (12-byte header, JSON chunk, optional BIN chunk), checking every length.
fn split_glb(bytes: &[u8]) -> Res<Glb<'_>> {
    let cont = |t: String| problem(Kind::Container, t);
    if bytes.len() < 12 {
        return Err(cont(format!(
            "truncated GLB: {} bytes, shorter than the 12-byte header",
            bytes.len()
        )));
    }
    let version = read_u32(bytes, 4).unwrap_or(0);
    if version != 2 {
        return Err(cont(format!("GLB version {version} is not 2")));
    }
    let declared = read_u32(bytes, 8).unwrap_or(0) as usize;
    if declared > bytes.len() {
        return Err(cont(format!(
            "truncated GLB: header says {declared} bytes, file has {}",
            bytes.len()
        )));
    }
    if declared < 20 {
        return Err(cont(format!(
            "GLB header says {declared} bytes, too short for a JSON chunk"
        )));
    }
    let body = &bytes[..declared];
    let mut at = 12usize;
    let mut json = None;
    let mut bin = None;
    let mut chunk_index = 0usize;
    while at < body.len() {
        let (Some(length), Some(ty)) = (read_u32(body, at), read_u32(body, at + 4)) else {
            return Err(cont(format!(
                "truncated GLB: chunk {chunk_index} header at byte {at} is cut short ({} bytes)",
                body.len()
            )));
        };
        let start = at + 8;
        let end = start
            .checked_add(length as usize)
            .filter(|&e| e <= body.len());
        let Some(end) = end else {
            return Err(cont(format!(
                "truncated GLB: chunk {chunk_index} says {length} bytes at byte {start}, but the \
                 file has {}",
                body.len()
            )));
        };
        let data = &body[start..end];
        match &ty.to_le_bytes() {
            b"JSON" if chunk_index == 0 => json = Some(data),
            b"JSON" => return Err(cont("GLB has a second JSON chunk".to_string())),
            b"BIN\0" if chunk_index == 1 => bin = Some(data),
            b"BIN\0" => {
                return Err(cont(format!(
                    "GLB BIN chunk at position {chunk_index} (it must follow the JSON chunk)"
                )))
            }
            _ if chunk_index == 0 => {
                return Err(cont("GLB does not start with a JSON chunk".to_string()))
            }
            // Unknown chunk types after the first two are to be ignored (glTF 2.0, 4.4.3).
            _ => {}
        }
        // Chunks are padded to 4 bytes.
        at = end.div_ceil(4).saturating_mul(4);
        chunk_index += 1;
    }
    match json {
        Some(json) => Ok(Glb { json, bin }),
        None => Err(cont("GLB has no JSON chunk".to_string())),
    }
}

/// Describes where an accessor is used, for error messages.
struct Use<'a> {
    semantic: &'a str,
    mesh: &'a str,
    primitive: usize,
}

impl std::fmt::Display for Use<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} of mesh \"{}\" primitive {}",
            self.semantic, self.mesh, self.primitive
        )
    }
}

fn dims_name(d: Dimensions) -> &'static str {
    match d {
        Dimensions::Scalar => "SCALAR",
        Dimensions::Vec2 => "VEC2",
        Dimensions::Vec3 => "VEC3",
        Dimensions::Vec4 => "VEC4",
        Dimensions::Mat2 => "MAT2",
        Dimensions::Mat3 => "MAT3",
        Dimensions::Mat4 => "MAT4",
    }
}

fn type_name(t: DataType) -> &'static str {
    match t {
        DataType::I8 => "BYTE",
        DataType::U8 => "UNSIGNED_BYTE",
        DataType::I16 => "SHORT",
        DataType::U16 => "UNSIGNED_SHORT",
        DataType::U32 => "UNSIGNED_INT",
        DataType::F32 => "FLOAT",
    }
}

fn dims_count(d: Dimensions) -> usize {
    match d {
        Dimensions::Scalar => 1,
        Dimensions::Vec2 => 2,
        Dimensions::Vec3 => 3,
        Dimensions::Vec4 => 4,
        Dimensions::Mat2 => 4,
        Dimensions::Mat3 => 9,
        Dimensions::Mat4 => 16,
    }
}

/// Reads one component at `bytes[0..size]` as `f32`, applying glTF's normalisation rules.
fn component_f32(t: DataType, normalized: bool, b: &[u8]) -> f32 {
    match t {
        DataType::F32 => f32::from_le_bytes([b[0], b[1], b[2], b[3]]),
        DataType::U8 if normalized => b[0] as f32 / 255.0,
        DataType::U8 => b[0] as f32,
        DataType::I8 if normalized => (b[0] as i8 as f32 / 127.0).max(-1.0),
        DataType::I8 => b[0] as i8 as f32,
        DataType::U16 if normalized => u16::from_le_bytes([b[0], b[1]]) as f32 / 65535.0,
        DataType::U16 => u16::from_le_bytes([b[0], b[1]]) as f32,
        DataType::I16 if normalized => {
            (i16::from_le_bytes([b[0], b[1]]) as f32 / 32767.0).max(-1.0)
        }
        DataType::I16 => i16::from_le_bytes([b[0], b[1]]) as f32,
        DataType::U32 => u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f32,
    }
}

/// Reads one unsigned integer component.
fn component_u32(t: DataType, b: &[u8]) -> u32 {
    match t {
        DataType::U8 => b[0] as u32,
        DataType::U16 => u16::from_le_bytes([b[0], b[1]]) as u32,
        DataType::U32 => u32::from_le_bytes([b[0], b[1], b[2], b[3]]),
        // Callers only pass unsigned types.
        DataType::I8 | DataType::I16 | DataType::F32 => 0,
    }
}

/// What an attribute's accessor may hold.
struct Accept {
    dims: Dimensions,
    /// Accepted (component type, normalized) pairs.
    types: &'static [(DataType, bool)],
    expected: &'static str,
}

const ACCEPT_VEC3_FLOAT: Accept = Accept {
    dims: Dimensions::Vec3,
    types: &[(DataType::F32, false)],
    expected: "VEC3 of FLOAT",
};
const ACCEPT_VEC4_FLOAT: Accept = Accept {
    dims: Dimensions::Vec4,
    types: &[(DataType::F32, false)],
    expected: "VEC4 of FLOAT",
};
const ACCEPT_TEXCOORD: Accept = Accept {
    dims: Dimensions::Vec2,
    types: &[
        (DataType::F32, false),
        (DataType::U8, true),
        (DataType::U16, true),
    ],
    expected: "VEC2 of FLOAT, or of normalized UNSIGNED_BYTE or UNSIGNED_SHORT",
};

/// A located run of accessor elements: element `i` is at `data[i * stride..][..elem_size]`.
struct Elements<'b> {
    data: &'b [u8],
    stride: usize,
    elem_size: usize,
    count: usize,
}

impl Elements<'_> {
    fn get(&self, i: usize) -> &[u8] {
        debug_assert!(i < self.count);
        &self.data[i * self.stride..i * self.stride + self.elem_size]
    }
}

/// Everything needed while loading one file.
struct Loader<'a> {
    doc: gltf::Document,
    /// The JSON text, for the few fields the `gltf` crate does not expose.
    json: &'a [u8],
    /// The JSON as a generic value, parsed on first need.
    raw: OnceCell<Option<gltf::json::Value>>,
    base_dir: Option<&'a Path>,
    buffers: Vec<Vec<u8>>,
    warnings: RefCell<Vec<String>>,
}

/// The bytes of a `data:` URI (`None` if `uri` is not one).
fn decode_data_uri(uri: &str) -> Option<Result<Vec<u8>, String>> {
    let rest = uri.strip_prefix("data:")?;
    let Some((header, payload)) = rest.split_once(',') else {
        return Some(Err("data URI has no ',' separator".to_string()));
    };
    // The media type is not needed: buffers are bytes and images are recognised by content.
    if !header.ends_with(";base64") {
        return Some(Ok(percent_decode(payload)));
    }
    Some(
        base64::engine::general_purpose::STANDARD
            .decode(payload.trim())
            .map_err(|e| format!("data URI is not valid base64: {e}")),
    )
}

/// The bytes of `s` with `%XX` escapes decoded.
fn percent_decode(s: &str) -> Vec<u8> {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' && i + 2 < b.len() {
            let hex = std::str::from_utf8(&b[i + 1..i + 3])
                .ok()
                .and_then(|h| u8::from_str_radix(h, 16).ok());
            if let Some(v) = hex {
                out.push(v);
                i += 3;
                continue;
            }
        }
        out.push(b[i]);
        i += 1;
    }
    out
}

/// True when `uri` starts with a scheme (`http:`, `file:`, ...), which this loader does not
/// fetch. Single letters are Windows drive letters, not schemes.
fn has_scheme(uri: &str) -> bool {
    match uri.find(':') {
        Some(i) if i > 1 => uri[..i]
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '+' || c == '-' || c == '.'),
        _ => false,
    }
}

impl<'a> Loader<'a> {
    fn load(bytes: &[u8], base_dir: Option<&'a Path>) -> Res<Scene> {
        let (json_bytes, bin) = if bytes.starts_with(b"glTF") {
            let glb = split_glb(bytes)?;
            (glb.json, glb.bin)
        } else {
            (bytes, None)
        };
        let doc = parse_document(json_bytes)?;
        let mut loader = Loader {
            doc,
            json: json_bytes,
            raw: OnceCell::new(),
            base_dir,
            buffers: Vec::new(),
            warnings: RefCell::new(Vec::new()),
        };
        for ext in loader.doc.extensions_used() {
            if !SUPPORTED_EXTENSIONS.contains(&ext) {
                loader.warn(format!("extension {ext} is not supported and is ignored"));
            }
        }
        loader.load_buffers(bin)?;
        loader.build_scene()
    }

    fn warn(&self, text: String) {
        self.warnings.borrow_mut().push(text);
    }

    /// Resolves a relative URI against the base folder.
    fn resolve(&self, uri: &str, what: &str) -> Res<PathBuf> {
        if has_scheme(uri) {
            return Err(problem(
                Kind::Unsupported,
                format!("{what}: URI \"{uri}\" has a scheme; only relative file paths and data: URIs are supported"),
            ));
        }
        let Some(base) = self.base_dir else {
            return Err(problem(
                Kind::Io,
                format!(
                    "{what}: cannot resolve \"{uri}\": the scene was given in memory with no base folder"
                ),
            ));
        };
        let decoded = percent_decode(uri);
        let rel = String::from_utf8_lossy(&decoded).into_owned();
        Ok(base.join(rel))
    }

    fn load_buffers(&mut self, bin: Option<&[u8]>) -> Res<()> {
        let mut buffers = Vec::new();
        for buffer in self.doc.buffers() {
            let i = buffer.index();
            let length = buffer.length();
            let what = format!("buffer {i}");
            let mut data = match buffer.source() {
                gltf::buffer::Source::Bin => {
                    let Some(bin) = bin else {
                        return Err(data_err(format!(
                            "{what} refers to the GLB BIN chunk, but there is none"
                        )));
                    };
                    if i != 0 {
                        return Err(data_err(format!(
                            "{what} refers to the GLB BIN chunk; only buffer 0 may"
                        )));
                    }
                    bin.to_vec()
                }
                gltf::buffer::Source::Uri(uri) => match decode_data_uri(uri) {
                    Some(Ok(bytes)) => bytes,
                    Some(Err(e)) => return Err(data_err(format!("{what}: {e}"))),
                    None => {
                        let path = self.resolve(uri, &what)?;
                        read_prefix(&path, length).map_err(|e| {
                            problem(Kind::Io, format!("{what}: cannot read \"{uri}\": {e}"))
                        })?
                    }
                },
            };
            if data.len() < length {
                return Err(data_err(format!(
                    "{what} declares {length} bytes, but its data has {}",
                    data.len()
                )));
            }
            data.truncate(length);
            buffers.push(data);
        }
        self.buffers = buffers;
        Ok(())
    }

    /// The bytes of buffer view `view`, after checking it lies inside its buffer.
    fn view_bytes(&self, view: &gltf::buffer::View) -> Res<&[u8]> {
        let buffer = &self.buffers[view.buffer().index()];
        let start = view.offset();
        let end = start.checked_add(view.length());
        match end {
            Some(end) if end <= buffer.len() => Ok(&buffer[start..end]),
            _ => Err(data_err(format!(
                "buffer view {} (bytes {start}..{}) lies outside buffer {} ({} bytes)",
                view.index(),
                start as u128 + view.length() as u128,
                view.buffer().index(),
                buffer.len()
            ))),
        }
    }

    /// Locates `count` elements of `elem_size` bytes starting at `offset` in `view`, spaced by
    /// the view's stride (or packed), checking they stay inside the view.
    fn locate<'s>(
        &'s self,
        view: &gltf::buffer::View,
        offset: usize,
        count: usize,
        elem_size: usize,
        allow_stride: bool,
        what: &dyn Fn() -> String,
    ) -> Res<Elements<'s>> {
        let data = self.view_bytes(view)?;
        let stride = match view.stride() {
            Some(s) if !allow_stride => {
                return Err(data_err(format!(
                    "{}: buffer view {} has byteStride {s}, which is not allowed here",
                    what(),
                    view.index()
                )))
            }
            Some(s) if s < elem_size => {
                return Err(data_err(format!(
                "{}: buffer view {} has byteStride {s}, smaller than the element size {elem_size}",
                what(),
                view.index()
            )))
            }
            Some(s) => s,
            None => elem_size,
        };
        let end = if count == 0 {
            offset as u128
        } else {
            offset as u128 + (count as u128 - 1) * stride as u128 + elem_size as u128
        };
        if end > data.len() as u128 || offset > data.len() {
            return Err(data_err(format!(
                "{} reads bytes {offset}..{end} past the end of buffer view {} ({} bytes)",
                what(),
                view.index(),
                data.len()
            )));
        }
        Ok(Elements {
            data: &data[offset..],
            stride,
            elem_size,
            count,
        })
    }

    /// Reads a float attribute accessor as `n`-component tuples (after checking its type).
    fn read_floats(
        &self,
        accessor: &gltf::Accessor,
        accept: &Accept,
        usage: &Use,
    ) -> Res<Vec<f32>> {
        let what = || format!("accessor {} ({usage})", accessor.index());
        let (t, norm, dims) = (
            accessor.data_type(),
            accessor.normalized(),
            accessor.dimensions(),
        );
        if dims != accept.dims || !accept.types.contains(&(t, norm)) {
            return Err(data_err(format!(
                "{} is {}{} of {}; expected {}",
                what(),
                if norm { "normalized " } else { "" },
                dims_name(dims),
                type_name(t),
                accept.expected
            )));
        }
        let n = dims_count(dims);
        let csize = t.size();
        let count = accessor.count();
        let mut out = Vec::new();
        match accessor.view() {
            Some(view) => {
                let el = self.locate(&view, accessor.offset(), count, n * csize, true, &what)?;
                out.reserve_exact(count * n);
                for i in 0..count {
                    let e = el.get(i);
                    for c in 0..n {
                        out.push(component_f32(t, norm, &e[c * csize..]));
                    }
                }
            }
            None => {
                // A sparse accessor without a buffer view starts from zeros; its size is bounded
                // by the sparse data checked below only, so bound the count by the buffers.
                let total: usize = self.buffers.iter().map(Vec::len).sum();
                if count > total.max(1) * 4 {
                    return Err(data_err(format!(
                        "{} declares {count} elements with no buffer view, more than the file's data can hold",
                        what()
                    )));
                }
                out = vec![0.0; count * n];
            }
        }
        if let Some(sparse) = accessor.sparse() {
            let k = sparse.count();
            if k > count {
                return Err(data_err(format!(
                    "{}: sparse count {k} exceeds the accessor count {count}",
                    what()
                )));
            }
            let indices = sparse.indices();
            let it = match indices.index_type() {
                gltf::accessor::sparse::IndexType::U8 => DataType::U8,
                gltf::accessor::sparse::IndexType::U16 => DataType::U16,
                gltf::accessor::sparse::IndexType::U32 => DataType::U32,
            };
            let swhat = || format!("{} sparse indices", what());
            let iel = self.locate(
                &indices.view(),
                indices.offset(),
                k,
                it.size(),
                false,
                &swhat,
            )?;
            let values = sparse.values();
            let vwhat = || format!("{} sparse values", what());
            let vel = self.locate(&values.view(), values.offset(), k, n * csize, false, &vwhat)?;
            let mut previous: Option<u32> = None;
            for j in 0..k {
                let idx = component_u32(it, iel.get(j));
                if idx as usize >= count || previous.is_some_and(|p| idx <= p) {
                    return Err(data_err(format!(
                        "{}: sparse index {j} is {idx}; indices must increase and stay below {count}",
                        what()
                    )));
                }
                previous = Some(idx);
                let e = vel.get(j);
                for c in 0..n {
                    out[idx as usize * n + c] = component_f32(t, norm, &e[c * csize..]);
                }
            }
        }
        Ok(out)
    }

    /// Reads an index accessor.
    fn read_indices(&self, accessor: &gltf::Accessor, usage: &Use) -> Res<Vec<u32>> {
        let what = || format!("accessor {} ({usage})", accessor.index());
        let (t, norm, dims) = (
            accessor.data_type(),
            accessor.normalized(),
            accessor.dimensions(),
        );
        let ok_type = matches!(t, DataType::U8 | DataType::U16 | DataType::U32);
        if dims != Dimensions::Scalar || !ok_type || norm || accessor.sparse().is_some() {
            return Err(data_err(format!(
                "{} is {}{}{} of {}; expected SCALAR of UNSIGNED_BYTE, UNSIGNED_SHORT or UNSIGNED_INT",
                what(),
                if accessor.sparse().is_some() { "sparse " } else { "" },
                if norm { "normalized " } else { "" },
                dims_name(dims),
                type_name(t)
            )));
        }
        let Some(view) = accessor.view() else {
            return Err(data_err(format!("{} has no buffer view", what())));
        };
        let el = self.locate(
            &view,
            accessor.offset(),
            accessor.count(),
            t.size(),
            true,
            &what,
        )?;
        Ok((0..el.count).map(|i| component_u32(t, el.get(i))).collect())
    }
}

/// Reads at most `length` bytes of the file at `path` (the rest of a longer file is not needed).
fn read_prefix(path: &Path, length: usize) -> Result<Vec<u8>, String> {
    let file = std::fs::File::open(path).map_err(|e| io_text(&e))?;
    let size = file.metadata().map_err(|e| io_text(&e))?.len();
    let want = (length as u64).min(size);
    let mut out = Vec::with_capacity(want as usize);
    file.take(want)
        .read_to_end(&mut out)
        .map_err(|e| io_text(&e))?;
    Ok(out)
}

/// Parses and validates the JSON. The `gltf` crate's validation indexes the POSITION accessor
/// without a bounds check, so that index is checked first; `extensionsRequired` is checked
/// against [`SUPPORTED_EXTENSIONS`] here (the crate does not know KHR_materials_specular).
fn parse_document(json: &[u8]) -> Res<gltf::Document> {
    let mut root: gltf::json::Root = gltf::json::deserialize::from_slice(json)
        .map_err(|e| problem(Kind::Json, format!("invalid glTF JSON: {e}")))?;
    for ext in &root.extensions_required {
        if !SUPPORTED_EXTENSIONS.contains(&ext.as_str()) {
            return Err(problem(
                Kind::Unsupported,
                format!("the file requires extension {ext}, which is not supported"),
            ));
        }
    }
    root.extensions_required.clear();
    // `gltf::Image::source` unwraps these.
    for (i, image) in root.images.iter().enumerate() {
        let ok = match (&image.buffer_view, &image.uri) {
            (Some(_), None) => image.mime_type.is_some(),
            (None, Some(_)) => true,
            _ => false,
        };
        if !ok {
            return Err(problem(
                Kind::Json,
                format!(
                    "invalid glTF: images[{i}] needs either a uri, or a bufferView with a mimeType"
                ),
            ));
        }
    }
    let accessor_count = root.accessors.len();
    for (m, mesh) in root.meshes.iter().enumerate() {
        for (p, prim) in mesh.primitives.iter().enumerate() {
            for (semantic, index) in &prim.attributes {
                if index.value() >= accessor_count {
                    let name = match semantic {
                        gltf::json::validation::Checked::Valid(s) => s.to_string(),
                        gltf::json::validation::Checked::Invalid => "an attribute".to_string(),
                    };
                    return Err(problem(
                        Kind::Json,
                        format!(
                            "invalid glTF: meshes[{m}].primitives[{p}].attributes.{name}: accessor {} does not exist ({accessor_count} accessors)",
                            index.value()
                        ),
                    ));
                }
            }
        }
    }
    gltf::Document::from_json(root).map_err(|e| match e {
        gltf::Error::Validation(errors) => {
            let mut text = String::from("invalid glTF:");
            for (path, err) in errors.iter().take(3) {
                text.push_str(&format!(" {path}: {err};"));
            }
            text.pop();
            if errors.len() > 3 {
                text.push_str(&format!(" (and {} more)", errors.len() - 3));
            }
            problem(Kind::Json, text)
        }
        other => problem(Kind::Json, format!("invalid glTF: {other}")),
    })
}

/// One primitive's triangles and attributes, before merging into its mesh.
struct PrimData {
    positions: Vec<Vec3>,
    normals: Option<Vec<Vec3>>,
    tangents: Option<Vec<Vec4>>,
    uvs: [Option<Vec<Vec2>>; 2],
    tris: Vec<[u32; 3]>,
    material: u32,
}

impl PrimData {
    /// Gives every triangle its own three vertices with the face normal (flat shading).
    fn unweld_flat(self) -> PrimData {
        let corners = || self.tris.iter().flat_map(|t| t.iter().map(|&v| v as usize));
        let positions: Vec<Vec3> = corners().map(|v| self.positions[v]).collect();
        let normals = self
            .tris
            .iter()
            .flat_map(|t| {
                let [a, b, c] = t.map(|v| self.positions[v as usize]);
                let n = (b - a).cross(c - a).normalize_or(Vec3::Z);
                [n; 3]
            })
            .collect();
        let tangents = self
            .tangents
            .as_ref()
            .map(|t| corners().map(|v| t[v]).collect());
        let uvs = [0, 1].map(|k| {
            self.uvs[k]
                .as_ref()
                .map(|uv| corners().map(|v| uv[v]).collect())
        });
        let tris = (0..self.tris.len() as u32)
            .map(|i| [3 * i, 3 * i + 1, 3 * i + 2])
            .collect();
        PrimData {
            positions,
            normals: Some(normals),
            tangents,
            uvs,
            tris,
            material: self.material,
        }
    }
}

/// True when the triangle has (numerically) zero area: twice its area is at most 1e-7 times
/// its longest edge squared (computed in f64, so huge coordinates do not overflow).
fn is_degenerate(a: Vec3, b: Vec3, c: Vec3) -> bool {
    let (a, b, c) = (a.as_dvec3(), b.as_dvec3(), c.as_dvec3());
    let twice_area = (b - a).cross(c - a).length();
    let longest2 = (b - a)
        .length_squared()
        .max((c - a).length_squared())
        .max((c - b).length_squared());
    let has_area = twice_area > 1e-7 * longest2;
    !has_area
}

/// The first non-finite value in `values`, as (element index, value).
fn first_non_finite(values: &[f32], n: usize) -> Option<(usize, f32)> {
    values
        .iter()
        .position(|v| !v.is_finite())
        .map(|i| (i / n, values[i]))
}

/// Checks that every value of a material or light parameter is finite and in `[lo, hi]`.
fn check_range(what: &str, field: &str, values: &[f32], lo: f32, hi: f32) -> Res<()> {
    for &v in values {
        if !(v.is_finite() && v >= lo && v <= hi) {
            let range = if hi.is_infinite() {
                format!("[{lo}, ∞)")
            } else {
                format!("[{lo}, {hi}]")
            };
            return Err(data_err(format!(
                "{what}: {field} {values:?} is outside {range}"
            )));
        }
    }
    Ok(())
}

/// KHR_texture_transform as an affine map: uv' = T · R · S · uv, with the extension's rotation
/// matrix R = [[cos r, sin r], [−sin r, cos r]] (rows), i.e. a positive rotation turns the
/// texture counter-clockwise in uv space with v pointing down.
pub fn texture_transform_affine(offset: Vec2, rotation: f32, scale: Vec2) -> Affine2 {
    let (sin, cos) = rotation.sin_cos();
    Affine2::from_mat2_translation(
        Mat2::from_cols(
            Vec2::new(cos, -sin) * scale.x,
            Vec2::new(sin, cos) * scale.y,
        ),
        offset,
    )
}

/// A KHR_texture_transform read from a texture info.
struct TexTransform {
    offset: [f32; 2],
    rotation: f32,
    scale: [f32; 2],
    tex_coord: Option<u32>,
}

fn wrap_mode(w: gltf::texture::WrappingMode) -> WrapMode {
    match w {
        gltf::texture::WrappingMode::Repeat => WrapMode::Repeat,
        gltf::texture::WrappingMode::MirroredRepeat => WrapMode::MirroredRepeat,
        gltf::texture::WrappingMode::ClampToEdge => WrapMode::ClampToEdge,
    }
}

/// Decodes a PNG or JPEG to RGBA texels in [0, 1], refusing oversized images before decoding.
fn decode_image(bytes: &[u8], what: &str) -> Res<(u32, u32, Vec<Vec4>)> {
    let img_err = |t: String| problem(Kind::Image, format!("{what}: {t}"));
    let reader = image::ImageReader::new(Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| img_err(io_text(&e)))?;
    let format = match reader.format() {
        Some(f @ (image::ImageFormat::Png | image::ImageFormat::Jpeg)) => f,
        Some(f) => {
            return Err(img_err(format!(
                "{f:?} images are not supported (PNG and JPEG are)"
            )))
        }
        None => {
            return Err(img_err(
                "unrecognized image format (PNG and JPEG are supported)".to_string(),
            ))
        }
    };
    let (width, height) = reader
        .into_dimensions()
        .map_err(|e| img_err(format!("cannot decode: {e}")))?;
    if width == 0 || height == 0 {
        return Err(img_err(format!("image is {width}×{height} texels")));
    }
    if width > MAX_TEXTURE_SIDE
        || height > MAX_TEXTURE_SIDE
        || width as u64 * height as u64 > MAX_TEXTURE_TEXELS
    {
        return Err(img_err(format!(
            "image is {width}×{height} texels, more than the limit of {MAX_TEXTURE_SIDE} per side \
             and {MAX_TEXTURE_TEXELS} in all"
        )));
    }
    let mut reader = image::ImageReader::with_format(Cursor::new(bytes), format);
    let mut limits = image::Limits::default();
    limits.max_image_width = Some(MAX_TEXTURE_SIDE);
    limits.max_image_height = Some(MAX_TEXTURE_SIDE);
    limits.max_alloc = Some(MAX_TEXTURE_TEXELS * 8);
    reader.limits(limits);
    let decoded = reader
        .decode()
        .map_err(|e| img_err(format!("cannot decode: {e}")))?;
    let rgba = decoded.to_rgba32f();
    let texels = rgba.pixels().map(|p| Vec4::from_array(p.0)).collect();
    Ok((rgba.width(), rgba.height(), texels))
}

fn mode_name(mode: Mode) -> &'static str {
    match mode {
        Mode::Points => "POINTS",
        Mode::Lines => "LINES",
        Mode::LineLoop => "LINE_LOOP",
        Mode::LineStrip => "LINE_STRIP",
        Mode::Triangles => "TRIANGLES",
        Mode::TriangleStrip => "TRIANGLE_STRIP",
        Mode::TriangleFan => "TRIANGLE_FAN",
    }
}

impl Loader<'_> {
    fn build_scene(self) -> Res<Scene> {
        let mut scene = Scene {
            materials: self
                .doc
                .materials()
                .map(|m| self.convert_material(&m))
                .collect::<Res<Vec<_>>>()?,
            textures: self.load_textures()?,
            ..Scene::default()
        };
        let nodes: Vec<gltf::Node> = self.doc.nodes().collect();
        let placed = self.traverse(&nodes)?;

        // Meshes used by placed nodes, in glTF mesh order.
        let meshes: Vec<gltf::Mesh> = self.doc.meshes().collect();
        let mut used: Vec<usize> = placed
            .iter()
            .filter_map(|&(n, _)| nodes[n].mesh().map(|m| m.index()))
            .collect();
        used.sort_unstable();
        used.dedup();
        let mut slot_of_mesh: HashMap<usize, u32> = HashMap::new();
        let mut emissive_mesh: Vec<bool> = Vec::new();
        let mut default_material = None;
        for m in used {
            let mesh = self.build_mesh(&meshes[m], &mut scene.materials, &mut default_material)?;
            if mesh.indices.is_empty() {
                self.warn(format!(
                    "mesh \"{}\" has no triangles; its instances are skipped",
                    mesh.name
                ));
                continue;
            }
            let emissive = mesh
                .material_of_triangle
                .iter()
                .any(|&mat| scene.materials[mat as usize].is_emissive());
            slot_of_mesh.insert(m, scene.meshes.len() as u32);
            emissive_mesh.push(emissive);
            scene.meshes.push(mesh);
        }

        for &(n, world) in &placed {
            let node = &nodes[n];
            let node_name = node.name().map(str::to_string);
            let label = match &node_name {
                Some(name) => format!("node {n} \"{name}\""),
                None => format!("node {n}"),
            };
            if let Some(mesh) = node.mesh() {
                if node.skin().is_some() {
                    self.warn(format!(
                        "{label}: skins are not applied; the mesh is drawn in its bind pose"
                    ));
                }
                if let Some(&slot) = slot_of_mesh.get(&mesh.index()) {
                    let det = world.determinant();
                    let invertible = det.abs() > 0.0;
                    if emissive_mesh[slot as usize] && !invertible {
                        return Err(data_err(format!(
                            "{label} places emissive mesh \"{}\" with a singular transform (zero-area emitters)",
                            scene.meshes[slot as usize].name
                        )));
                    }
                    scene.instances.push(Instance {
                        mesh: slot,
                        world_from_object: Affine3A::from_mat4(world),
                        name: node_name.clone().unwrap_or_else(|| format!("node{n}")),
                    });
                }
            }
            if let Some(camera) = node.camera() {
                self.add_camera(&mut scene, &camera, node_name.as_deref(), &label, world)?;
            }
            if let Some(light) = node.light() {
                self.add_light(&mut scene, &light, node_name.as_deref(), &label, world)?;
            }
        }
        scene.warnings = self.warnings.into_inner();
        Ok(scene)
    }

    fn add_camera(
        &self,
        scene: &mut Scene,
        camera: &gltf::Camera,
        node_name: Option<&str>,
        label: &str,
        world: Mat4,
    ) -> Res<()> {
        let name = camera
            .name()
            .or(node_name)
            .map(str::to_string)
            .unwrap_or_else(|| format!("camera{}", scene.cameras.len()));
        match camera.projection() {
            gltf::camera::Projection::Perspective(p) => {
                let yfov = p.yfov();
                if !(yfov > 0.0 && yfov < std::f32::consts::PI) {
                    return Err(data_err(format!(
                        "camera \"{name}\": yfov {yfov} is outside (0, π)"
                    )));
                }
                let invertible = world.determinant().abs() > 0.0;
                if !invertible {
                    return Err(data_err(format!(
                        "camera \"{name}\" on {label} has a singular transform"
                    )));
                }
                let (_, rotation, translation) = world.to_scale_rotation_translation();
                let rotation = rotation.normalize();
                if !(rotation.is_finite() && translation.is_finite()) {
                    return Err(data_err(format!(
                        "camera \"{name}\" on {label} has a transform without a rotation"
                    )));
                }
                scene.cameras.push(Camera {
                    name,
                    world_from_camera: Affine3A::from_rotation_translation(rotation, translation),
                    yfov,
                });
            }
            gltf::camera::Projection::Orthographic(_) => self.warn(format!(
                "camera \"{name}\" on {label} is orthographic; only perspective cameras are supported, skipped"
            )),
        }
        Ok(())
    }

    fn add_light(
        &self,
        scene: &mut Scene,
        light: &gltf::khr_lights_punctual::Light,
        node_name: Option<&str>,
        label: &str,
        world: Mat4,
    ) -> Res<()> {
        let name = light
            .name()
            .or(node_name)
            .map(str::to_string)
            .unwrap_or_else(|| format!("light{}", light.index()));
        let what = format!("light {} \"{name}\"", light.index());
        check_range(&what, "color", &light.color(), 0.0, f32::INFINITY)?;
        check_range(&what, "intensity", &[light.intensity()], 0.0, f32::INFINITY)?;
        let range = light.range();
        if let Some(r) = range {
            if !(r.is_finite() && r > 0.0) {
                return Err(data_err(format!("{what}: range {r} is not positive")));
            }
        }
        let kind = match light.kind() {
            gltf::khr_lights_punctual::Kind::Point => PunctualKind::Point,
            gltf::khr_lights_punctual::Kind::Directional => PunctualKind::Directional,
            gltf::khr_lights_punctual::Kind::Spot {
                inner_cone_angle,
                outer_cone_angle,
            } => {
                let ok = inner_cone_angle >= 0.0
                    && inner_cone_angle < outer_cone_angle
                    && outer_cone_angle <= std::f32::consts::FRAC_PI_2;
                if !ok {
                    return Err(data_err(format!(
                        "{what}: cone angles inner {inner_cone_angle}, outer {outer_cone_angle} \
                         must satisfy 0 ≤ inner < outer ≤ π/2"
                    )));
                }
                PunctualKind::Spot {
                    inner_cone_angle,
                    outer_cone_angle,
                }
            }
        };
        let position = world.transform_point3(Vec3::ZERO);
        let direction = world.transform_vector3(Vec3::NEG_Z).normalize_or_zero();
        let direction = if direction == Vec3::ZERO {
            if kind != PunctualKind::Point {
                return Err(data_err(format!(
                    "{what} on {label}: the node transform collapses the light's direction"
                )));
            }
            Vec3::NEG_Z
        } else {
            direction
        };
        scene.lights.push(PunctualLight {
            name,
            kind,
            intensity: Vec3::from_array(light.color()) * light.intensity(),
            position,
            direction,
            range,
        });
        Ok(())
    }

    /// The nodes of the scene to render with their global transforms, in node order.
    fn traverse(&self, nodes: &[gltf::Node]) -> Res<Vec<(usize, Mat4)>> {
        let scene = self
            .doc
            .default_scene()
            .or_else(|| self.doc.scenes().next());
        let roots: Vec<usize> = match scene {
            Some(s) => s.nodes().map(|n| n.index()).collect(),
            None => {
                let mut is_child = vec![false; nodes.len()];
                for node in nodes {
                    for child in node.children() {
                        is_child[child.index()] = true;
                    }
                }
                if !nodes.is_empty() {
                    self.warn("the file has no scene; every root node is placed".to_string());
                }
                (0..nodes.len()).filter(|&n| !is_child[n]).collect()
            }
        };
        let mut visited = vec![false; nodes.len()];
        let mut stack: Vec<(usize, Mat4)> =
            roots.iter().rev().map(|&r| (r, Mat4::IDENTITY)).collect();
        let mut placed = Vec::new();
        while let Some((n, parent)) = stack.pop() {
            if visited[n] {
                return Err(data_err(format!(
                    "node {n} is reached twice in the node hierarchy (a cycle, or a node with two parents)"
                )));
            }
            visited[n] = true;
            let world = parent * node_local_transform(&nodes[n])?;
            if !world.is_finite() {
                return Err(data_err(format!(
                    "node {n}: its global transform is not finite"
                )));
            }
            placed.push((n, world));
            let children: Vec<usize> = nodes[n].children().map(|c| c.index()).collect();
            stack.extend(children.into_iter().rev().map(|c| (c, world)));
        }
        placed.sort_by_key(|&(n, _)| n);
        Ok(placed)
    }
}

/// A node's local transform (matrix, or translation · rotation · scale).
fn node_local_transform(node: &gltf::Node) -> Res<Mat4> {
    let n = node.index();
    match node.transform() {
        gltf::scene::Transform::Matrix { matrix } => {
            let m = Mat4::from_cols_array_2d(&matrix);
            if !m.is_finite() {
                return Err(data_err(format!("node {n}: matrix is not finite")));
            }
            let last_row = m.row(3);
            if (last_row - Vec4::W).abs().max_element() > 1e-6 {
                return Err(data_err(format!(
                    "node {n}: matrix is not affine (last row {last_row})"
                )));
            }
            Ok(m)
        }
        gltf::scene::Transform::Decomposed {
            translation,
            rotation,
            scale,
        } => {
            let (t, s) = (Vec3::from_array(translation), Vec3::from_array(scale));
            let q = Quat::from_array(rotation);
            if !(t.is_finite() && s.is_finite() && q.is_finite()) {
                return Err(data_err(format!(
                    "node {n}: translation, rotation or scale is not finite"
                )));
            }
            let has_length = q.length() > 1e-6;
            if !has_length {
                return Err(data_err(format!(
                    "node {n}: rotation quaternion {rotation:?} has zero length"
                )));
            }
            Ok(Mat4::from_scale_rotation_translation(s, q.normalize(), t))
        }
    }
}

impl Loader<'_> {
    /// The generic JSON value (parsed once, only when a field is not exposed by `gltf`).
    fn raw_json(&self) -> Option<&gltf::json::Value> {
        self.raw
            .get_or_init(|| gltf::json::deserialize::from_slice(self.json).ok())
            .as_ref()
    }

    /// `materials[i].normalTexture.extensions.KHR_texture_transform`, which the `gltf` crate
    /// does not expose.
    fn normal_texture_transform(&self, material: usize) -> Res<Option<TexTransform>> {
        let Some(value) = self.raw_json().and_then(|v| {
            v.get("materials")?
                .get(material)?
                .get("normalTexture")?
                .get("extensions")?
                .get("KHR_texture_transform")
        }) else {
            return Ok(None);
        };
        let bad = || {
            data_err(format!(
                "material {material}: normalTexture KHR_texture_transform is malformed"
            ))
        };
        let pair = |key: &str, default: [f32; 2]| -> Res<[f32; 2]> {
            match value.get(key) {
                None => Ok(default),
                Some(v) => {
                    let a = v.as_array().filter(|a| a.len() == 2).ok_or_else(bad)?;
                    let x = a[0].as_f64().ok_or_else(bad)? as f32;
                    let y = a[1].as_f64().ok_or_else(bad)? as f32;
                    Ok([x, y])
                }
            }
        };
        let rotation = match value.get("rotation") {
            None => 0.0,
            Some(v) => v.as_f64().ok_or_else(bad)? as f32,
        };
        let tex_coord = match value.get("texCoord") {
            None => None,
            Some(v) => Some(
                v.as_u64()
                    .and_then(|t| u32::try_from(t).ok())
                    .ok_or_else(bad)?,
            ),
        };
        Ok(Some(TexTransform {
            offset: pair("offset", [0.0, 0.0])?,
            rotation,
            scale: pair("scale", [1.0, 1.0])?,
            tex_coord,
        }))
    }

    /// A material's use of a texture, with its texture transform and coordinate set.
    fn texture_ref(
        &self,
        what: &str,
        slot: &str,
        texture: usize,
        tex_coord: u32,
        transform: Option<TexTransform>,
    ) -> Res<Option<TextureRef>> {
        let mut affine = Affine2::IDENTITY;
        let mut tex_coord = tex_coord;
        if let Some(t) = transform {
            let values = [t.offset[0], t.offset[1], t.rotation, t.scale[0], t.scale[1]];
            if values.iter().any(|v| !v.is_finite()) {
                return Err(data_err(format!(
                    "{what}: {slot} KHR_texture_transform has non-finite values"
                )));
            }
            affine = texture_transform_affine(
                Vec2::from_array(t.offset),
                t.rotation,
                Vec2::from_array(t.scale),
            );
            tex_coord = t.tex_coord.unwrap_or(tex_coord);
        }
        if tex_coord > 1 {
            self.warn(format!(
                "{what}: {slot} uses TEXCOORD_{tex_coord}; only TEXCOORD_0 and TEXCOORD_1 are loaded, so the texture is not used"
            ));
            return Ok(None);
        }
        Ok(Some(TextureRef {
            texture: texture as u32,
            tex_coord,
            transform: affine,
        }))
    }

    fn info_ref(
        &self,
        what: &str,
        slot: &str,
        info: Option<gltf::texture::Info>,
    ) -> Res<Option<TextureRef>> {
        let Some(info) = info else { return Ok(None) };
        let transform = info.texture_transform().map(|t| TexTransform {
            offset: t.offset(),
            rotation: t.rotation(),
            scale: t.scale(),
            tex_coord: t.tex_coord(),
        });
        self.texture_ref(
            what,
            slot,
            info.texture().index(),
            info.tex_coord(),
            transform,
        )
    }

    fn convert_material(&self, m: &gltf::Material) -> Res<Material> {
        let index = m.index().unwrap_or(0);
        let name = m
            .name()
            .map(str::to_string)
            .unwrap_or_else(|| format!("material{index}"));
        let what = format!("material {index} \"{name}\"");
        let pbr = m.pbr_metallic_roughness();
        check_range(&what, "baseColorFactor", &pbr.base_color_factor(), 0.0, 1.0)?;
        check_range(&what, "metallicFactor", &[pbr.metallic_factor()], 0.0, 1.0)?;
        check_range(
            &what,
            "roughnessFactor",
            &[pbr.roughness_factor()],
            0.0,
            1.0,
        )?;
        check_range(&what, "emissiveFactor", &m.emissive_factor(), 0.0, 1.0)?;
        let strength = m.emissive_strength().unwrap_or(1.0);
        check_range(&what, "emissiveStrength", &[strength], 0.0, f32::INFINITY)?;
        let emissive = Vec3::from_array(m.emissive_factor()) * strength;
        if !emissive.is_finite() {
            return Err(data_err(format!("{what}: emissive radiance overflows")));
        }
        if m.alpha_mode() != gltf::material::AlphaMode::Opaque {
            self.warn(format!(
                "{what}: alphaMode {:?} is not supported; rendered opaque",
                m.alpha_mode()
            ));
        }
        let (normal_texture, normal_scale) = match m.normal_texture() {
            Some(nt) => {
                check_range(
                    &what,
                    "normalTexture.scale",
                    &[nt.scale()],
                    f32::MIN,
                    f32::MAX,
                )?;
                let transform = self.normal_texture_transform(index)?;
                let r = self.texture_ref(
                    &what,
                    "normalTexture",
                    nt.texture().index(),
                    nt.tex_coord(),
                    transform,
                )?;
                (r, nt.scale())
            }
            None => (None, 1.0),
        };
        let mut material = Material {
            name: name.clone(),
            base_color: Vec4::from_array(pbr.base_color_factor()),
            base_color_texture: self.info_ref(
                &what,
                "baseColorTexture",
                pbr.base_color_texture(),
            )?,
            metallic: pbr.metallic_factor(),
            roughness: pbr.roughness_factor(),
            metallic_roughness_texture: self.info_ref(
                &what,
                "metallicRoughnessTexture",
                pbr.metallic_roughness_texture(),
            )?,
            emissive,
            emissive_texture: self.info_ref(&what, "emissiveTexture", m.emissive_texture())?,
            normal_texture,
            normal_scale,
            double_sided: m.double_sided(),
            ..Material::default()
        };
        if let Some(spec) = m.specular() {
            check_range(&what, "specularFactor", &[spec.specular_factor()], 0.0, 1.0)?;
            check_range(
                &what,
                "specularColorFactor",
                &spec.specular_color_factor(),
                0.0,
                f32::INFINITY,
            )?;
            material.specular = spec.specular_factor();
            material.specular_color = Vec3::from_array(spec.specular_color_factor());
            material.specular_texture =
                self.info_ref(&what, "specularTexture", spec.specular_texture())?;
            material.specular_color_texture =
                self.info_ref(&what, "specularColorTexture", spec.specular_color_texture())?;
        }
        Ok(material)
    }

    /// The encoded bytes of an image and a label for messages.
    fn image_bytes(&self, image: &gltf::Image) -> Res<(Vec<u8>, String)> {
        let i = image.index();
        match image.source() {
            gltf::image::Source::View { view, .. } => {
                let label = match image.name() {
                    Some(n) => format!("image {i} \"{n}\""),
                    None => format!("image {i}"),
                };
                let bytes = self
                    .view_bytes(&view)
                    .map_err(|p| data_err(format!("{label}: {}", p.text)))?;
                Ok((bytes.to_vec(), label))
            }
            gltf::image::Source::Uri { uri, .. } => {
                if let Some(decoded) = decode_data_uri(uri) {
                    let label = format!("image {i}");
                    return decoded
                        .map(|bytes| (bytes, label.clone()))
                        .map_err(|e| problem(Kind::Image, format!("{label}: {e}")));
                }
                let what = format!("image {i}");
                let path = self.resolve(uri, &what)?;
                let bytes = std::fs::read(&path).map_err(|e| {
                    problem(
                        Kind::Image,
                        format!("{what}: cannot read \"{uri}\": {}", io_text(&e)),
                    )
                })?;
                Ok((bytes, format!("image {i} \"{uri}\"")))
            }
        }
    }

    /// Decodes every glTF texture (each image once), in glTF texture order.
    fn load_textures(&self) -> Res<Vec<Texture>> {
        let mut decoded: HashMap<usize, (u32, u32, Vec<Vec4>, String)> = HashMap::new();
        let mut textures = Vec::new();
        for texture in self.doc.textures() {
            let image = texture.source();
            if let std::collections::hash_map::Entry::Vacant(slot) = decoded.entry(image.index()) {
                let (bytes, label) = self.image_bytes(&image)?;
                let (w, h, texels) = decode_image(&bytes, &label)?;
                let name = image
                    .name()
                    .map(str::to_string)
                    .or_else(|| match image.source() {
                        gltf::image::Source::Uri { uri, .. } if !uri.starts_with("data:") => {
                            Some(uri.to_string())
                        }
                        _ => None,
                    })
                    .unwrap_or_else(|| format!("image{}", image.index()));
                slot.insert((w, h, texels, name));
            }
            let (width, height, texels, image_name) = &decoded[&image.index()];
            let sampler = texture.sampler();
            textures.push(Texture {
                name: texture
                    .name()
                    .map(str::to_string)
                    .unwrap_or_else(|| image_name.clone()),
                width: *width,
                height: *height,
                texels: texels.clone(),
                wrap_s: wrap_mode(sampler.wrap_s()),
                wrap_t: wrap_mode(sampler.wrap_t()),
                nearest: sampler.mag_filter() == Some(gltf::texture::MagFilter::Nearest),
            });
        }
        Ok(textures)
    }
}

impl Loader<'_> {
    /// Reads one primitive (positions, attributes, triangles), dropping zero-area triangles.
    /// Returns `None` for modes that are not triangles.
    fn read_primitive(
        &self,
        mesh_name: &str,
        p: usize,
        prim: &gltf::Primitive,
        material: u32,
        emissive: bool,
        degenerate: &mut usize,
    ) -> Res<Option<PrimData>> {
        let mode = prim.mode();
        if !matches!(
            mode,
            Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan
        ) {
            self.warn(format!(
                "mesh \"{mesh_name}\" primitive {p}: mode {} is not triangles; skipped",
                mode_name(mode)
            ));
            return Ok(None);
        }
        let here = format!("mesh \"{mesh_name}\" primitive {p}");
        let usage = |semantic: &'static str| Use {
            semantic,
            mesh: mesh_name,
            primitive: p,
        };
        let Some(position_accessor) = prim.get(&gltf::Semantic::Positions) else {
            return Err(data_err(format!("{here} has no POSITION")));
        };
        let raw = self.read_floats(&position_accessor, &ACCEPT_VEC3_FLOAT, &usage("POSITION"))?;
        if let Some((v, x)) = first_non_finite(&raw, 3) {
            return Err(data_err(format!(
                "{here}: vertex {v} has a non-finite position ({x})"
            )));
        }
        let positions: Vec<Vec3> = raw.chunks_exact(3).map(Vec3::from_slice).collect();
        let vertex_count = positions.len();
        if u32::try_from(vertex_count).is_err() {
            return Err(data_err(format!("{here} has more than 2^32 vertices")));
        }
        // Attribute counts must match POSITION's.
        let check_count = |semantic: &'static str, accessor: &gltf::Accessor| -> Res<()> {
            if accessor.count() != vertex_count {
                return Err(data_err(format!(
                    "accessor {} ({}) has {} elements, but POSITION has {vertex_count}",
                    accessor.index(),
                    usage(semantic),
                    accessor.count()
                )));
            }
            Ok(())
        };
        let mut normals = None;
        if let Some(a) = prim.get(&gltf::Semantic::Normals) {
            check_count("NORMAL", &a)?;
            let raw = self.read_floats(&a, &ACCEPT_VEC3_FLOAT, &usage("NORMAL"))?;
            if let Some((v, x)) = first_non_finite(&raw, 3) {
                return Err(data_err(format!(
                    "{here}: vertex {v} has a non-finite normal ({x})"
                )));
            }
            let n: Vec<Vec3> = raw
                .chunks_exact(3)
                .map(|c| Vec3::from_slice(c).normalize_or_zero())
                .collect();
            normals = Some(n);
        }
        let mut tangents = None;
        if let Some(a) = prim.get(&gltf::Semantic::Tangents) {
            check_count("TANGENT", &a)?;
            let raw = self.read_floats(&a, &ACCEPT_VEC4_FLOAT, &usage("TANGENT"))?;
            if let Some((v, x)) = first_non_finite(&raw, 4) {
                return Err(data_err(format!(
                    "{here}: vertex {v} has a non-finite tangent ({x})"
                )));
            }
            let t: Vec<Vec4> = raw
                .chunks_exact(4)
                .map(|c| {
                    let xyz = Vec3::from_slice(c).normalize_or_zero();
                    xyz.extend(if c[3] < 0.0 { -1.0 } else { 1.0 })
                })
                .collect();
            tangents = Some(t);
        }
        let mut uvs: [Option<Vec<Vec2>>; 2] = [None, None];
        for (k, uv) in uvs.iter_mut().enumerate() {
            let semantic = if k == 0 { "TEXCOORD_0" } else { "TEXCOORD_1" };
            if let Some(a) = prim.get(&gltf::Semantic::TexCoords(k as u32)) {
                check_count(semantic, &a)?;
                let raw = self.read_floats(&a, &ACCEPT_TEXCOORD, &usage(semantic))?;
                if let Some((v, x)) = first_non_finite(&raw, 2) {
                    return Err(data_err(format!(
                        "{here}: vertex {v} has a non-finite {semantic} ({x})"
                    )));
                }
                *uv = Some(raw.chunks_exact(2).map(Vec2::from_slice).collect());
            }
        }
        let indices: Vec<u32> = match prim.indices() {
            Some(a) => {
                let indices = self.read_indices(&a, &usage("indices"))?;
                if let Some((at, &i)) = indices
                    .iter()
                    .enumerate()
                    .find(|(_, &i)| i as usize >= vertex_count)
                {
                    return Err(data_err(format!(
                        "{here}: index {at} is {i}, but the primitive has {vertex_count} vertices"
                    )));
                }
                indices
            }
            None => (0..vertex_count as u32).collect(),
        };
        let corners: Vec<[u32; 3]> = match mode {
            Mode::Triangles => {
                if indices.len() % 3 != 0 {
                    return Err(data_err(format!(
                        "{here}: {} indices is not a multiple of 3",
                        indices.len()
                    )));
                }
                indices
                    .chunks_exact(3)
                    .map(|c| [c[0], c[1], c[2]])
                    .collect()
            }
            Mode::TriangleStrip => (0..indices.len().saturating_sub(2))
                .map(|i| {
                    if i % 2 == 0 {
                        [indices[i], indices[i + 1], indices[i + 2]]
                    } else {
                        [indices[i + 1], indices[i], indices[i + 2]]
                    }
                })
                .collect(),
            _ => (1..indices.len().saturating_sub(1))
                .map(|i| [indices[i], indices[i + 1], indices[0]])
                .collect(),
        };
        let mut tris = Vec::with_capacity(corners.len());
        for (t, tri) in corners.into_iter().enumerate() {
            let [a, b, c] = tri.map(|v| positions[v as usize]);
            if is_degenerate(a, b, c) {
                if emissive {
                    return Err(data_err(format!(
                        "mesh \"{mesh_name}\" primitive {p} triangle {t} is emissive and has zero area"
                    )));
                }
                *degenerate += 1;
            } else {
                tris.push(tri);
            }
        }
        // Zero-length normals get the area-weighted normal of the triangles around them.
        if let Some(normals) = normals.as_mut() {
            if normals.contains(&Vec3::ZERO) {
                let mut sum = vec![Vec3::ZERO; vertex_count];
                for tri in &tris {
                    let [a, b, c] = tri.map(|v| positions[v as usize]);
                    let face = (b - a).cross(c - a);
                    for &v in tri {
                        sum[v as usize] += face;
                    }
                }
                for (n, s) in normals.iter_mut().zip(sum) {
                    if *n == Vec3::ZERO {
                        *n = s.normalize_or(Vec3::Z);
                    }
                }
                self.warn(format!(
                    "{here}: zero-length normals replaced by face normals"
                ));
            }
        }
        if tangents
            .as_ref()
            .is_some_and(|t| t.iter().any(|t| t.truncate() == Vec3::ZERO))
        {
            self.warn(format!(
                "{here}: zero-length tangents; tangents dropped for this primitive"
            ));
            tangents = None;
        }
        Ok(Some(PrimData {
            positions,
            normals,
            tangents,
            uvs,
            tris,
            material,
        }))
    }

    /// Builds one [`Mesh`] from all triangle primitives of a glTF mesh.
    fn build_mesh(
        &self,
        mesh: &gltf::Mesh,
        materials: &mut Vec<Material>,
        default_material: &mut Option<u32>,
    ) -> Res<Mesh> {
        let name = mesh
            .name()
            .map(str::to_string)
            .unwrap_or_else(|| format!("mesh{}", mesh.index()));
        let mut prims = Vec::new();
        let mut degenerate = 0usize;
        if mesh.primitives().any(|p| p.morph_targets().len() > 0) {
            self.warn(format!(
                "mesh \"{name}\": morph targets are not applied; the base shape is drawn"
            ));
        }
        for (p, prim) in mesh.primitives().enumerate() {
            let material = match prim.material().index() {
                Some(i) => i as u32,
                None => *default_material.get_or_insert_with(|| {
                    materials.push(Material::default());
                    (materials.len() - 1) as u32
                }),
            };
            let emissive = materials[material as usize].is_emissive();
            if let Some(data) =
                self.read_primitive(&name, p, &prim, material, emissive, &mut degenerate)?
            {
                prims.push(data);
            }
        }
        if degenerate > 0 {
            let plural = if degenerate == 1 { "" } else { "s" };
            self.warn(format!(
                "mesh \"{name}\": {degenerate} zero-area triangle{plural} dropped"
            ));
        }

        let any_normals = prims.iter().any(|p| p.normals.is_some());
        let any_tangents = prims.iter().any(|p| p.tangents.is_some());
        let all_tangents = !prims.is_empty() && prims.iter().all(|p| p.tangents.is_some());
        if any_tangents && !all_tangents {
            self.warn(format!(
                "mesh \"{name}\": only some primitives have tangents; tangents dropped for the whole mesh"
            ));
        }
        let any_uv = [0, 1].map(|k| prims.iter().any(|p| p.uvs[k].is_some()));

        let mut out = Mesh {
            name,
            normals: any_normals.then(Vec::new),
            tangents: all_tangents.then(Vec::new),
            uvs: any_uv.map(|present| present.then(Vec::new)),
            ..Mesh::default()
        };
        for prim in prims {
            let prim = if any_normals && prim.normals.is_none() {
                prim.unweld_flat()
            } else {
                prim
            };
            let base = out.positions.len();
            let n = prim.positions.len();
            if u32::try_from(base + n).is_err() {
                return Err(data_err(format!(
                    "mesh \"{}\" has more than 2^32 vertices",
                    out.name
                )));
            }
            if let (Some(dst), Some(src)) = (out.normals.as_mut(), prim.normals) {
                dst.extend(src);
            }
            if let (Some(dst), Some(src)) = (out.tangents.as_mut(), prim.tangents) {
                dst.extend(src);
            }
            for (dst, src) in out.uvs.iter_mut().zip(prim.uvs) {
                if let Some(dst) = dst.as_mut() {
                    match src {
                        Some(src) => dst.extend(src),
                        None => dst.extend(std::iter::repeat(Vec2::ZERO).take(n)),
                    }
                }
            }
            out.positions.extend(prim.positions);
            let base = base as u32;
            out.indices
                .extend(prim.tris.iter().map(|t| t.map(|v| v + base)));
            out.material_of_triangle
                .extend(std::iter::repeat(prim.material).take(prim.tris.len()));
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn data(path: &str) -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/data")
            .join(path)
    }

    /// Loads a bad fixture and checks the one-line message names the file and the problem.
    fn expect_error(fixture: &str, phrases: &[&str]) -> LoadError {
        let path = data(&format!("bad/{fixture}"));
        let err = match load(&path) {
            Ok(_) => panic!("{fixture}: expected an error, the file loaded"),
            Err(e) => e,
        };
        let text = err.to_string();
        assert!(
            text.starts_with(&format!("{}: ", path.display())),
            "{fixture}: expected the message to start with the file name, saw {text:?}"
        );
        assert!(
            !text.contains('\n'),
            "{fixture}: message is not one line: {text:?}"
        );
        for p in phrases {
            assert!(text.contains(p), "{fixture}: expected {p:?} in {text:?}");
        }
        err
    }

    #[test]
    fn truncated_glb_is_refused() {
        let e = expect_error(
            "truncated.glb",
            &["truncated GLB: header says 3740 bytes, file has 2244"],
        );
        assert!(matches!(e, LoadError::Container { .. }), "{e:?}");
    }

    #[test]
    fn accessor_past_its_view_is_refused() {
        let e = expect_error(
            "accessor_out_of_range.gltf",
            &["accessor 0 (POSITION of mesh \"Tri\" primitive 0) reads bytes 0..1200 past the end of buffer view 0 (36 bytes)"],
        );
        assert!(matches!(e, LoadError::Data { .. }), "{e:?}");
    }

    #[test]
    fn missing_texture_is_refused() {
        let e = expect_error(
            "missing_texture.gltf",
            &[
                "image 0: cannot read \"textures/missing_wood.png\"",
                "No such file",
            ],
        );
        assert!(matches!(e, LoadError::Image { .. }), "{e:?}");
    }

    #[test]
    fn nan_vertex_is_refused() {
        expect_error(
            "nan_vertices.gltf",
            &["mesh \"Tri\" primitive 0: vertex 1 has a non-finite position (NaN)"],
        );
    }

    #[test]
    fn zero_area_emitter_is_refused() {
        expect_error(
            "zero_area_emitter.gltf",
            &["mesh \"Lamp\" primitive 0 triangle 0 is emissive and has zero area"],
        );
    }

    /// A one-mesh glTF document with `bin` as a base64 buffer; `body` holds the rest of the
    /// top-level JSON members (without the buffer).
    fn doc_with_buffer(body: &str, bin: &[u8]) -> Vec<u8> {
        let b64 = base64::engine::general_purpose::STANDARD.encode(bin);
        format!(
            r#"{{"asset":{{"version":"2.0"}},"buffers":[{{"byteLength":{},"uri":"data:application/octet-stream;base64,{b64}"}}],{body}}}"#,
            bin.len()
        )
        .into_bytes()
    }

    fn f32_bytes(v: &[f32]) -> Vec<u8> {
        v.iter().flat_map(|x| x.to_le_bytes()).collect()
    }

    const TRI: [f32; 9] = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0];

    /// A triangle mesh placed by each of `nodes` (JSON objects without the mesh member).
    fn triangle_doc(nodes: &[&str], extra: &str) -> Vec<u8> {
        let nodes_json: Vec<String> = nodes
            .iter()
            .map(|n| format!(r#"{{"mesh":0{}{n}}}"#, if n.is_empty() { "" } else { "," }))
            .collect();
        let roots: Vec<String> = (0..nodes.len()).map(|i| i.to_string()).collect();
        let body = format!(
            r#""scene":0,"scenes":[{{"nodes":[{}]}}],"nodes":[{}],
            "meshes":[{{"name":"T","primitives":[{{"attributes":{{"POSITION":0}}}}]}}],
            "accessors":[{{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}}],
            "bufferViews":[{{"buffer":0,"byteLength":36}}]{extra}"#,
            roots.join(","),
            nodes_json.join(",")
        );
        doc_with_buffer(&body, &f32_bytes(&TRI))
    }

    fn assert_affine_close(a: &Affine3A, b: &Affine3A, what: &str) {
        let d = (Mat4::from(*a) - Mat4::from(*b)).abs();
        let err = d.to_cols_array().iter().fold(0f32, |m, v| m.max(*v));
        assert!(err < 1e-5, "{what}: expected {b:?}, saw {a:?}");
    }

    #[test]
    fn scene_fixture_instances_share_one_mesh() {
        let s = load(&data("loader/scene.gltf")).expect("fixture loads");
        assert_eq!(s.meshes.len(), 2, "Quad and Lamp");
        let quad: Vec<&Instance> = s.instances.iter().filter(|i| i.mesh == 0).collect();
        assert_eq!(quad.len(), 2, "Quad is placed by nodes A and B");
        assert_eq!((quad[0].name.as_str(), quad[1].name.as_str()), ("A", "B"));
        // A = Root(T 0,1,0) · T(1,0,0) · R_y(90°) · S(2).
        let q = std::f32::consts::FRAC_1_SQRT_2;
        let a = Affine3A::from_translation(Vec3::Y)
            * Affine3A::from_scale_rotation_translation(
                Vec3::splat(2.0),
                Quat::from_xyzw(0.0, q, 0.0, q),
                Vec3::X,
            );
        assert_affine_close(&quad[0].world_from_object, &a, "node A");
        let p = quad[0].world_from_object.transform_point3(Vec3::X);
        assert!(
            (p - Vec3::new(1.0, 1.0, -2.0)).length() < 1e-5,
            "A maps +X to {p}"
        );
        let b = Affine3A::from_translation(Vec3::new(-1.0, 1.0, 0.0));
        assert_affine_close(&quad[1].world_from_object, &b, "node B");

        // Primitive 1 has no normals: unwelded with flat normals; its zero-area triangle dropped.
        let m = &s.meshes[0];
        assert_eq!(m.indices.len(), 3);
        assert_eq!(m.positions.len(), 7);
        let normals = m.normals.as_ref().expect("normals kept");
        assert!(
            (normals[6] - Vec3::Z).length() < 1e-6,
            "flat normal {}",
            normals[6]
        );
        assert_eq!(m.uvs[0].as_ref().map(Vec::len), Some(7), "uvs filled");
        assert!(m.uvs[1].is_none());
        assert_eq!(
            m.material_of_triangle,
            vec![0, 0, 2],
            "default material appended"
        );
        assert_eq!(s.materials[2].name, "default");
        assert!(s
            .warnings
            .iter()
            .any(|w| w.contains("1 zero-area triangle dropped")));
        assert!(s.warnings.iter().any(|w| w.contains("orthographic")));
    }

    #[test]
    fn scene_fixture_camera_lights_materials_textures() {
        let s = load(&data("loader/scene.gltf")).expect("fixture loads");
        // Camera: scale 3 removed, translation kept.
        assert_eq!(s.cameras.len(), 1);
        let c = &s.cameras[0];
        assert_eq!(c.name, "MainCam");
        assert!((c.yfov - 0.7).abs() < 1e-6);
        assert_affine_close(
            &c.world_from_camera,
            &Affine3A::from_translation(Vec3::new(0.0, 0.0, 5.0)),
            "camera",
        );

        assert_eq!(s.lights.len(), 3);
        let bulb = &s.lights[0];
        assert_eq!(
            (bulb.name.as_str(), bulb.kind),
            ("Bulb", PunctualKind::Point)
        );
        assert!((bulb.intensity - Vec3::new(10.0, 9.0, 8.0)).length() < 1e-5);
        assert!((bulb.position - Vec3::new(0.0, 3.0, 0.0)).length() < 1e-6);
        assert_eq!(bulb.range, Some(20.0));
        let spot = &s.lights[1];
        assert_eq!(
            spot.kind,
            PunctualKind::Spot {
                inner_cone_angle: 0.2,
                outer_cone_angle: 0.6
            }
        );
        assert!(
            (spot.direction - Vec3::NEG_Y).length() < 1e-5,
            "spot shines {}",
            spot.direction
        );
        let sun = &s.lights[2];
        assert_eq!(sun.kind, PunctualKind::Directional);
        assert!((sun.direction - Vec3::NEG_Z).length() < 1e-6);
        assert_eq!(sun.range, None);

        let m = &s.materials[0];
        assert_eq!(m.name, "Textured");
        assert!(m.double_sided);
        assert_eq!((m.metallic, m.roughness), (0.2, 0.6));
        assert_eq!(
            (m.specular, m.specular_color),
            (0.5, Vec3::new(0.9, 0.8, 0.7))
        );
        assert!(m.specular_texture.is_some());
        let bc = m.base_color_texture.as_ref().expect("base colour texture");
        assert_eq!(bc.tex_coord, 1, "KHR_texture_transform texCoord overrides");
        let expected = texture_transform_affine(Vec2::new(0.5, 0.25), 0.3, Vec2::new(2.0, 3.0));
        assert!(
            (bc.map(Vec2::new(0.3, 0.7)) - expected.transform_point2(Vec2::new(0.3, 0.7))).length()
                < 1e-6
        );
        let nt = m.normal_texture.as_ref().expect("normal texture");
        assert_eq!(m.normal_scale, 0.8);
        let expected = texture_transform_affine(Vec2::ZERO, 0.5, Vec2::ONE);
        assert!((nt.map(Vec2::X) - expected.transform_point2(Vec2::X)).length() < 1e-6);
        let e = &s.materials[1];
        assert!(
            (e.emissive - Vec3::new(4.0, 2.0, 1.0)).length() < 1e-6,
            "emissive × strength: {}",
            e.emissive
        );

        let t = &s.textures[0];
        assert_eq!((t.width, t.height, t.name.as_str()), (2, 2, "checker"));
        assert!(t.nearest);
        assert_eq!(
            (t.wrap_s, t.wrap_t),
            (WrapMode::ClampToEdge, WrapMode::MirroredRepeat)
        );
        // 16-bit PNG keeps its precision (1/65535 is not an 8-bit value).
        let texel = t.texels[3];
        let want = Vec4::new(1.0 / 65535.0, 32768.0 / 65535.0, 65534.0 / 65535.0, 1.0);
        assert!(
            (texel - want).abs().max_element() < 1e-7,
            "expected {want}, saw {texel}"
        );
    }

    #[test]
    fn glb_and_gltf_with_external_bin_give_the_same_scene() {
        let a = load(&data("loader/scene.gltf")).expect("gltf loads");
        let b = load(&data("loader/scene.glb")).expect("glb loads");
        let dbg = |s: &Scene| {
            format!(
                "{:?}{:?}{:?}{:?}{:?}{:?}{:?}",
                s.meshes, s.instances, s.materials, s.textures, s.cameras, s.lights, s.warnings
            )
        };
        assert!(dbg(&a) == dbg(&b), "the .gltf and .glb scenes differ");
    }

    #[test]
    fn trs_and_matrix_give_the_same_transform() {
        let r = Quat::from_axis_angle(Vec3::new(1.0, 2.0, 3.0).normalize(), 0.7);
        let (t, sc) = (Vec3::new(1.0, -2.0, 3.0), Vec3::new(0.5, 2.0, 1.5));
        let m = Mat4::from_scale_rotation_translation(sc, r, t).to_cols_array();
        let trs = format!(
            r#""translation":[{},{},{}],"rotation":[{},{},{},{}],"scale":[{},{},{}]"#,
            t.x, t.y, t.z, r.x, r.y, r.z, r.w, sc.x, sc.y, sc.z
        );
        let matrix = format!(
            r#""matrix":[{}]"#,
            m.iter()
                .map(|v| v.to_string())
                .collect::<Vec<_>>()
                .join(",")
        );
        let s =
            load_from_slice(&triangle_doc(&[&trs, &matrix], ""), None, "trs.gltf").expect("loads");
        assert_eq!((s.meshes.len(), s.instances.len()), (1, 2));
        assert_affine_close(
            &s.instances[0].world_from_object,
            &s.instances[1].world_from_object,
            "TRS vs matrix",
        );
        assert_eq!(s.instances[0].name, "node0");
    }

    #[test]
    fn texture_transform_follows_the_extension() {
        // Scale first, then rotation, then offset.
        let a = texture_transform_affine(Vec2::new(0.5, 0.25), 0.0, Vec2::new(2.0, 3.0));
        assert!((a.transform_point2(Vec2::ONE) - Vec2::new(2.5, 3.25)).length() < 1e-6);
        // Rotation matrix rows [[c, s], [-s, c]]: (1, 0) goes to (cos, -sin).
        let r = texture_transform_affine(Vec2::ZERO, std::f32::consts::FRAC_PI_2, Vec2::ONE);
        let p = r.transform_point2(Vec2::X);
        assert!((p - Vec2::new(0.0, -1.0)).length() < 1e-6, "saw {p}");
        let p = r.transform_point2(Vec2::Y);
        assert!((p - Vec2::new(1.0, 0.0)).length() < 1e-6, "saw {p}");
    }

    #[test]
    fn non_finite_and_cyclic_hierarchies_are_refused() {
        let doc = triangle_doc(&[r#""scale":[1e39,1,1]"#], "");
        let e = load_from_slice(&doc, None, "big.gltf")
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("big.gltf: node 0") && e.contains("not finite"),
            "{e}"
        );
        let doc = triangle_doc(&[r#""children":[1]"#, r#""children":[0]"#], "");
        let e = load_from_slice(&doc, None, "cycle.gltf")
            .unwrap_err()
            .to_string();
        assert!(e.contains("reached twice"), "{e}");
    }

    #[test]
    fn out_of_range_index_is_refused() {
        let mut bin = f32_bytes(&TRI);
        bin.extend([0u16, 1, 5, 0].iter().flat_map(|i| i.to_le_bytes()));
        let body = r#""scenes":[{"nodes":[0]}],"nodes":[{"mesh":0}],
            "meshes":[{"name":"M","primitives":[{"attributes":{"POSITION":0},"indices":1}]}],
            "accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]},
                         {"bufferView":1,"componentType":5123,"count":3,"type":"SCALAR"}],
            "bufferViews":[{"buffer":0,"byteLength":36},{"buffer":0,"byteOffset":36,"byteLength":8}]"#;
        let e = load_from_slice(&doc_with_buffer(body, &bin), None, "idx.gltf")
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "idx.gltf: mesh \"M\" primitive 0: index 2 is 5, but the primitive has 3 vertices"
        );
    }

    #[test]
    fn external_uri_without_base_dir_is_refused() {
        let json = br#"{"asset":{"version":"2.0"},"buffers":[{"byteLength":4,"uri":"x.bin"}]}"#;
        let e = load_from_slice(json, None, "mem").unwrap_err();
        assert!(matches!(e, LoadError::Io { .. }), "{e:?}");
        assert!(e.to_string().contains("no base folder"), "{e}");
    }

    #[test]
    fn lines_are_skipped_with_a_warning_and_strips_are_converted() {
        let quad: [f32; 12] = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 1.0, 1.0, 0.0];
        let body = r#""scenes":[{"nodes":[0]}],"nodes":[{"mesh":0}],
            "meshes":[{"primitives":[{"attributes":{"POSITION":0},"mode":5},{"attributes":{"POSITION":0},"mode":1}]}],
            "accessors":[{"bufferView":0,"componentType":5126,"count":4,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}],
            "bufferViews":[{"buffer":0,"byteLength":48}]"#;
        let s = load_from_slice(
            &doc_with_buffer(body, &f32_bytes(&quad)),
            None,
            "strip.gltf",
        )
        .expect("loads");
        assert_eq!(s.meshes[0].indices, vec![[0, 1, 2], [2, 1, 3]]);
        assert_eq!(s.meshes[0].name, "mesh0");
        assert!(
            s.warnings
                .iter()
                .any(|w| w.contains("mode LINES is not triangles")),
            "{:?}",
            s.warnings
        );
    }

    #[test]
    fn unsupported_required_extension_is_refused() {
        let json =
            br#"{"asset":{"version":"2.0"},"extensionsRequired":["KHR_draco_mesh_compression"]}"#;
        let e = load_from_slice(json, None, "draco.gltf").unwrap_err();
        assert!(matches!(e, LoadError::Unsupported { .. }), "{e:?}");
        assert!(e.to_string().contains("KHR_draco_mesh_compression"), "{e}");
    }

    /// Every truncation and many single-bit flips of a valid GLB must load or fail cleanly,
    /// never panic.
    #[test]
    fn corrupted_glbs_never_panic() {
        let glb = std::fs::read(data("loader/scene.glb")).expect("fixture");
        let mut variants: Vec<Vec<u8>> = (0..glb.len()).map(|n| glb[..n].to_vec()).collect();
        for (i, bit) in (0..glb.len()).flat_map(|i| [(i, i % 8), (i, (i * 5 + 3) % 8)]) {
            let mut v = glb.clone();
            v[i] ^= 1 << bit;
            variants.push(v);
        }
        let mut panics = Vec::new();
        for (k, v) in variants.iter().enumerate() {
            let r = std::panic::catch_unwind(|| {
                let _ = load_from_slice(v, None, "fuzz.glb");
            });
            if r.is_err() {
                panics.push(k);
            }
        }
        assert!(
            panics.is_empty(),
            "expected no panics over {} variants, saw {} (first variants: {:?})",
            variants.len(),
            panics.len(),
            &panics[..panics.len().min(10)]
        );
    }
}
