//! Embree, the only ray tracer `restir` uses: a safe API over the system library (Embree 4 or 3,
//! chosen by build.rs; `cfg(embree4)` / `cfg(embree3)` hide the differences here). No RTC type
//! leaves this module.
//!
//! Shape of the API (after embree-rs / embree4-rs, with the handles checked and errors reported):
//! [`Device`] → [`SceneBuilder`] (a mesh is built once as its own Embree scene and placed by
//! instances, or given in world space and placed in the top-level scene directly) →
//! [`SceneBuilder::commit`] → [`TraceScene`], the only type that traces, and the only one that is
//! `Sync`. Hits name the instance (instances and placed meshes share one numbering) and the
//! triangle; the caller owns the geometry.
//! A mesh may carry a [`HitFilter`] (alpha cut-outs): Embree then asks it about every hit on
//! that mesh, for closest-hit and occlusion queries alike; meshes without one cost nothing.

mod filter;
mod sys;

use filter::FilterSlot;
pub use filter::{CandidateHit, HitFilter};

use std::ffi::{c_char, c_void, CStr};
use std::ptr;
use std::sync::{Arc, Mutex};

use glam::{Affine3A, Vec3};

/// Which Embree major version this build links.
#[cfg(embree4)]
pub const EMBREE_MAJOR: u32 = 4;
/// Which Embree major version this build links.
#[cfg(not(embree4))]
pub const EMBREE_MAJOR: u32 = 3;

/// Embree's "no geometry" id.
const INVALID_ID: u32 = u32::MAX;

/// Errors from Embree.
#[derive(Debug, thiserror::Error)]
pub enum EmbreeError {
    /// `rtcNewDevice` failed.
    #[error("Embree could not create a device: {0}")]
    Device(String),
    /// An Embree call reported an error through the device's error callback.
    #[error("Embree error {code} during {during}: {message}")]
    Call {
        /// RTCError code.
        code: u32,
        /// What we were doing.
        during: &'static str,
        /// Embree's message.
        message: String,
    },
    /// Embree returned a null handle.
    #[error("Embree returned no {0} (out of memory?)")]
    Null(&'static str),
    /// A mesh or scene is too large for Embree's 32-bit ids.
    #[error("{0} is too large for Embree (more than 2^32 - 2 items)")]
    TooLarge(&'static str),
}

struct DeviceInner {
    raw: sys::RTCDevice,
    /// Messages from the error callback since the last check; boxed so its address is stable.
    messages: Box<Mutex<Vec<String>>>,
}

// SAFETY: an RTCDevice may be used from any thread (Embree's API is thread-safe for device
// calls); the message buffer is behind a Mutex.
unsafe impl Send for DeviceInner {}
// SAFETY: as above.
unsafe impl Sync for DeviceInner {}

impl Drop for DeviceInner {
    fn drop(&mut self) {
        // SAFETY: `raw` is a valid device we own; every scene holding it has been dropped
        // (they hold an Arc to this).
        unsafe { sys::rtcReleaseDevice(self.raw) };
    }
}

unsafe extern "C" fn error_callback(user: *mut c_void, code: sys::RTCError, msg: *const c_char) {
    if user.is_null() {
        return;
    }
    // SAFETY: `user` is the `Mutex<Vec<String>>` boxed in `DeviceInner`, alive as long as the
    // device that calls us.
    let messages = unsafe { &*(user as *const Mutex<Vec<String>>) };
    let text = if msg.is_null() {
        String::new()
    } else {
        // SAFETY: Embree passes a NUL-terminated message valid for this call.
        unsafe { CStr::from_ptr(msg) }
            .to_string_lossy()
            .into_owned()
    };
    if let Ok(mut m) = messages.lock() {
        m.push(format!("{text} (code {code})"));
    }
}

/// An Embree device.
#[derive(Clone)]
pub struct Device {
    inner: Arc<DeviceInner>,
}

impl Device {
    /// Creates a device with Embree's default configuration and registers the error callback.
    pub fn new() -> Result<Device, EmbreeError> {
        // SAFETY: a null config string is allowed and means defaults.
        let raw = unsafe { sys::rtcNewDevice(ptr::null()) };
        if raw.is_null() {
            // SAFETY: rtcGetDeviceError(NULL) returns the error of the last failed rtcNewDevice.
            let code = unsafe { sys::rtcGetDeviceError(ptr::null_mut()) };
            return Err(EmbreeError::Device(format!("error code {code}")));
        }
        let messages: Box<Mutex<Vec<String>>> = Box::new(Mutex::new(Vec::new()));
        let user = &*messages as *const Mutex<Vec<String>> as *mut c_void;
        // SAFETY: `raw` is valid; `user` points into a Box that lives as long as the device
        // (both are owned by DeviceInner and the device is released first in Drop).
        unsafe { sys::rtcSetDeviceErrorFunction(raw, Some(error_callback), user) };
        Ok(Device {
            inner: Arc::new(DeviceInner { raw, messages }),
        })
    }

    /// Embree's version as "major.minor.patch".
    pub fn version(&self) -> String {
        // SAFETY: valid device; the property query has no other preconditions.
        let v =
            unsafe { sys::rtcGetDeviceProperty(self.inner.raw, sys::RTC_DEVICE_PROPERTY_VERSION) };
        format!("{}.{}.{}", v / 10000, (v / 100) % 100, v % 100)
    }

    /// Turns a pending device error into `Err`.
    fn check(&self, during: &'static str) -> Result<(), EmbreeError> {
        // SAFETY: valid device.
        let code = unsafe { sys::rtcGetDeviceError(self.inner.raw) };
        let messages = self
            .inner
            .messages
            .lock()
            .map(|mut m| std::mem::take(&mut *m))
            .unwrap_or_default();
        if code == sys::RTC_ERROR_NONE && messages.is_empty() {
            return Ok(());
        }
        Err(EmbreeError::Call {
            code,
            during,
            message: if messages.is_empty() {
                "no message".to_string()
            } else {
                messages.join("; ")
            },
        })
    }
}

/// A mesh built into its own Embree scene, ready to be instanced.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MeshId(u32);

/// Collects meshes and instances; [`SceneBuilder::commit`] builds the acceleration structures.
pub struct SceneBuilder {
    device: Device,
    /// One committed Embree scene per mesh.
    meshes: Vec<sys::RTCScene>,
    /// The hit filters Embree's callbacks call (their addresses are the geometries' user
    /// pointers); they move into the [`TraceScene`] and outlive its Embree scenes. Boxed so that
    /// each keeps its address when the vector grows.
    #[allow(clippy::vec_box)]
    filters: Vec<Box<FilterSlot>>,
    /// The top-level scene of instances.
    top: sys::RTCScene,
    instances: u32,
}

/// Releases Embree scenes owned by a builder or a traceable scene.
fn release_scenes(top: sys::RTCScene, meshes: &[sys::RTCScene]) {
    for &m in meshes {
        // SAFETY: each mesh scene was created by rtcNewScene and is released once, here.
        unsafe { sys::rtcReleaseScene(m) };
    }
    if !top.is_null() {
        // SAFETY: as above, for the top-level scene.
        unsafe { sys::rtcReleaseScene(top) };
    }
}

impl SceneBuilder {
    /// An empty scene on `device`.
    pub fn new(device: &Device) -> Result<SceneBuilder, EmbreeError> {
        // SAFETY: valid device.
        let top = unsafe { sys::rtcNewScene(device.inner.raw) };
        if top.is_null() {
            device.check("creating a scene")?;
            return Err(EmbreeError::Null("scene"));
        }
        // SAFETY: `top` is a valid scene; robust traversal avoids missed edge hits (light leaks).
        unsafe { sys::rtcSetSceneFlags(top, sys::RTC_SCENE_FLAG_ROBUST) };
        Ok(SceneBuilder {
            device: device.clone(),
            meshes: Vec::new(),
            filters: Vec::new(),
            top,
            instances: 0,
        })
    }

    /// Builds a triangle mesh (object space) once; place it with [`SceneBuilder::add_instance`].
    /// Indices must be smaller than `positions.len()` (checked). With a `filter`, every hit on
    /// the mesh (any instance, any query) is kept only when the filter calls it opaque.
    pub fn add_mesh(
        &mut self,
        positions: &[Vec3],
        indices: &[[u32; 3]],
        filter: Option<Box<dyn HitFilter>>,
    ) -> Result<MeshId, EmbreeError> {
        let geom = self.triangle_geometry(positions, indices, filter)?;
        // SAFETY: valid device.
        let scene = unsafe { sys::rtcNewScene(self.device.inner.raw) };
        if scene.is_null() {
            // SAFETY: `geom` is valid and released once.
            unsafe { sys::rtcReleaseGeometry(geom) };
            self.device.check("creating a mesh scene")?;
            return Err(EmbreeError::Null("mesh scene"));
        }
        self.meshes.push(scene);
        // SAFETY: `geom` and `scene` are valid (the scene is owned by `self.meshes`, released in
        // Drop); attaching takes its own reference, so the geometry is released here once.
        unsafe {
            sys::rtcSetSceneFlags(scene, sys::RTC_SCENE_FLAG_ROBUST);
            sys::rtcAttachGeometryByID(scene, geom, 0);
            sys::rtcReleaseGeometry(geom);
            sys::rtcCommitScene(scene);
        }
        self.device.check("building a mesh")?;
        Ok(MeshId(self.meshes.len() as u32 - 1))
    }

    /// Places a triangle mesh given in world space directly in the top-level scene, without an
    /// instance: one acceleration structure less to enter for every ray that meets it, for a
    /// mesh the world uses once. Returns the instance index hits report, numbered with those of
    /// [`SceneBuilder::add_instance`]. Indices and `filter` as for [`SceneBuilder::add_mesh`].
    pub fn add_placed_mesh(
        &mut self,
        world_positions: &[Vec3],
        indices: &[[u32; 3]],
        filter: Option<Box<dyn HitFilter>>,
    ) -> Result<u32, EmbreeError> {
        let id = self.next_instance_id()?;
        let geom = self.triangle_geometry(world_positions, indices, filter)?;
        // SAFETY: `geom` and `self.top` are valid; attaching takes its own reference, so the
        // geometry is released here once.
        unsafe {
            sys::rtcAttachGeometryByID(self.top, geom, id);
            sys::rtcReleaseGeometry(geom);
        }
        self.device.check("placing a mesh")?;
        self.instances += 1;
        Ok(id)
    }

    /// The id the next instance or placed mesh gets.
    fn next_instance_id(&self) -> Result<u32, EmbreeError> {
        if self.instances >= INVALID_ID - 1 {
            return Err(EmbreeError::TooLarge("the instance list"));
        }
        Ok(self.instances)
    }

    /// A committed triangle geometry holding `positions` and `indices` (checked), with the hit
    /// filter, not yet attached to a scene; the caller attaches and releases it.
    fn triangle_geometry(
        &mut self,
        positions: &[Vec3],
        indices: &[[u32; 3]],
        filter: Option<Box<dyn HitFilter>>,
    ) -> Result<sys::RTCGeometry, EmbreeError> {
        if positions.len() >= INVALID_ID as usize || indices.len() >= INVALID_ID as usize {
            return Err(EmbreeError::TooLarge("a mesh"));
        }
        let n = positions.len() as u32;
        if indices.iter().flatten().any(|&i| i >= n) {
            return Err(EmbreeError::Call {
                code: sys::RTC_ERROR_INVALID_ARGUMENT,
                during: "adding a mesh",
                message: "a triangle index is out of range".to_string(),
            });
        }
        let dev = self.device.inner.raw;
        // SAFETY: valid device; the triangle type needs no other arguments.
        let geom = unsafe { sys::rtcNewGeometry(dev, sys::RTC_GEOMETRY_TYPE_TRIANGLE) };
        if geom.is_null() {
            self.device.check("creating a triangle geometry")?;
            return Err(EmbreeError::Null("triangle geometry"));
        }
        // SAFETY: `geom` is valid; Embree allocates (with its padding) a buffer of
        // `n` float3 items of 12 bytes.
        let vbuf = unsafe {
            sys::rtcSetNewGeometryBuffer(
                geom,
                sys::RTC_BUFFER_TYPE_VERTEX,
                0,
                sys::RTC_FORMAT_FLOAT3,
                12,
                n as usize,
            )
        } as *mut f32;
        // SAFETY: as above, `indices.len()` uint3 items of 12 bytes.
        let ibuf = unsafe {
            sys::rtcSetNewGeometryBuffer(
                geom,
                sys::RTC_BUFFER_TYPE_INDEX,
                0,
                sys::RTC_FORMAT_UINT3,
                12,
                indices.len(),
            )
        } as *mut u32;
        if (vbuf.is_null() && n > 0) || (ibuf.is_null() && !indices.is_empty()) {
            // SAFETY: `geom` is valid and released once.
            unsafe { sys::rtcReleaseGeometry(geom) };
            self.device.check("allocating mesh buffers")?;
            return Err(EmbreeError::Null("geometry buffer"));
        }
        if n > 0 {
            // SAFETY: `vbuf` holds at least 3·n floats (Embree allocated n float3 items).
            let v = unsafe { std::slice::from_raw_parts_mut(vbuf, 3 * n as usize) };
            for (dst, p) in v.chunks_exact_mut(3).zip(positions) {
                dst.copy_from_slice(&p.to_array());
            }
        }
        if !indices.is_empty() {
            // SAFETY: `ibuf` holds 3·len u32 (Embree allocated len uint3 items).
            let ix = unsafe { std::slice::from_raw_parts_mut(ibuf, 3 * indices.len()) };
            for (dst, t) in ix.chunks_exact_mut(3).zip(indices) {
                dst.copy_from_slice(t);
            }
        }
        if let Some(filter) = filter {
            let slot = Box::new(FilterSlot(filter));
            let user = FilterSlot::user_ptr(&slot);
            self.filters.push(slot);
            // SAFETY: `geom` is valid; `user` points into a Box kept by this builder and then by
            // the TraceScene, which releases the Embree scenes before dropping it, so Embree
            // never calls `filter_hits` with a dangling pointer. Embree 3 and 4 both invoke
            // geometry filters by default (Embree 4's scene flag concerns argument filters).
            unsafe {
                sys::rtcSetGeometryUserData(geom, user);
                sys::rtcSetGeometryIntersectFilterFunction(geom, Some(filter::filter_hits));
                sys::rtcSetGeometryOccludedFilterFunction(geom, Some(filter::filter_hits));
            }
        }
        // SAFETY: `geom` is valid.
        unsafe { sys::rtcCommitGeometry(geom) };
        Ok(geom)
    }

    /// Places `mesh` in the world; returns the instance index that hits will report
    /// (instances are numbered 0, 1, 2, ... in the order they are added).
    pub fn add_instance(
        &mut self,
        mesh: MeshId,
        world_from_object: &Affine3A,
    ) -> Result<u32, EmbreeError> {
        let child = *self
            .meshes
            .get(mesh.0 as usize)
            .ok_or(EmbreeError::Null("mesh for an instance"))?;
        let id = self.next_instance_id()?;
        let cols = world_from_object.to_cols_array(); // 12 floats, column-major 3x4
                                                      // SAFETY: valid device.
        let geom =
            unsafe { sys::rtcNewGeometry(self.device.inner.raw, sys::RTC_GEOMETRY_TYPE_INSTANCE) };
        if geom.is_null() {
            self.device.check("creating an instance")?;
            return Err(EmbreeError::Null("instance geometry"));
        }
        // SAFETY: `geom`, `child` and `self.top` are valid; the transform pointer refers to 12
        // floats in the column-major 3x4 layout named by the format; attaching takes its own
        // reference, so the geometry is released here once.
        unsafe {
            sys::rtcSetGeometryInstancedScene(geom, child);
            sys::rtcSetGeometryTransform(
                geom,
                0,
                sys::RTC_FORMAT_FLOAT3X4_COLUMN_MAJOR,
                cols.as_ptr() as *const c_void,
            );
            sys::rtcCommitGeometry(geom);
            sys::rtcAttachGeometryByID(self.top, geom, id);
            sys::rtcReleaseGeometry(geom);
        }
        self.device.check("adding an instance")?;
        self.instances += 1;
        Ok(id)
    }

    /// Builds the top-level acceleration structure.
    pub fn commit(mut self) -> Result<TraceScene, EmbreeError> {
        // SAFETY: `top` is valid; all attached geometries are committed.
        unsafe { sys::rtcCommitScene(self.top) };
        self.device.check("building the scene")?;
        let top = std::mem::replace(&mut self.top, ptr::null_mut());
        let meshes = std::mem::take(&mut self.meshes);
        let filters = std::mem::take(&mut self.filters);
        Ok(TraceScene {
            _device: self.device.clone(),
            top,
            meshes,
            _filters: filters,
        })
    }
}

impl Drop for SceneBuilder {
    fn drop(&mut self) {
        release_scenes(self.top, &self.meshes);
    }
}

/// A ray: `origin + t·dir` for `t` in `[tnear, tfar]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    /// Origin (world space).
    pub origin: Vec3,
    /// Direction (need not be unit; `t` is in units of its length).
    pub dir: Vec3,
    /// Start of the segment.
    pub tnear: f32,
    /// End of the segment.
    pub tfar: f32,
}

impl Ray {
    /// A ray from `origin` along `dir` up to `tfar`.
    pub fn new(origin: Vec3, dir: Vec3, tfar: f32) -> Ray {
        Ray {
            origin,
            dir,
            tnear: 0.0,
            tfar,
        }
    }
}

/// The closest hit of a ray.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Ray parameter of the hit.
    pub t: f32,
    /// Which instance (in `add_instance` order).
    pub instance: u32,
    /// Which triangle of the instanced mesh.
    pub prim: u32,
    /// Barycentric coordinate of vertex 1.
    pub u: f32,
    /// Barycentric coordinate of vertex 2.
    pub v: f32,
}

/// A committed scene: the only type that traces. `Sync`: trace from any number of threads.
pub struct TraceScene {
    _device: Device,
    top: sys::RTCScene,
    meshes: Vec<sys::RTCScene>,
    /// Called by Embree during traversal; dropped (as a field, after `Drop::drop` has released
    /// the Embree scenes) last.
    #[allow(clippy::vec_box)]
    _filters: Vec<Box<FilterSlot>>,
}

// SAFETY: a committed RTCScene is immutable here (no method changes it) and Embree documents
// rtcIntersect*/rtcOccluded* on a committed scene as thread-safe; the hit filters it calls are
// `Send + Sync` (a bound of `HitFilter`).
unsafe impl Send for TraceScene {}
// SAFETY: as above.
unsafe impl Sync for TraceScene {}

impl Drop for TraceScene {
    fn drop(&mut self) {
        release_scenes(self.top, &self.meshes);
    }
}

#[cfg(embree3)]
fn intersect_context() -> sys::RTCIntersectContext {
    // rtcInitIntersectContext is a static inline function in rtcore_ray.h; this is its body.
    sys::RTCIntersectContext {
        flags: sys::RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT,
        filter: None,
        instID: [INVALID_ID; sys::RTC_MAX_INSTANCE_LEVEL_COUNT as usize],
    }
}

/// The ray id that asks filters for fully covered surfaces only ([`CandidateHit::covered_only`]).
const COVERED_ONLY_ID: u32 = 1;

fn raw_ray(r: &Ray, covered_only: bool) -> sys::RTCRay {
    sys::RTCRay {
        org_x: r.origin.x,
        org_y: r.origin.y,
        org_z: r.origin.z,
        tnear: r.tnear,
        dir_x: r.dir.x,
        dir_y: r.dir.y,
        dir_z: r.dir.z,
        time: 0.0,
        tfar: r.tfar,
        mask: u32::MAX,
        id: if covered_only { COVERED_ONLY_ID } else { 0 },
        flags: 0,
    }
}

/// The instance index of a hit: the instance's (`inst_id`) when the hit is inside one, else the
/// top-level geometry's (`geom_id`), a mesh placed without an instance.
fn hit_instance(inst_id: u32, geom_id: u32) -> u32 {
    if inst_id != INVALID_ID {
        inst_id
    } else {
        geom_id
    }
}

fn empty_hit() -> sys::RTCHit {
    sys::RTCHit {
        geomID: INVALID_ID,
        primID: INVALID_ID,
        instID: [INVALID_ID; sys::RTC_MAX_INSTANCE_LEVEL_COUNT as usize],
        ..Default::default()
    }
}

impl TraceScene {
    /// The closest hit along `ray`, if any.
    pub fn intersect(&self, ray: &Ray) -> Option<Hit> {
        self.intersect_as(ray, false)
    }

    /// The closest hit along `ray` on a surface that stops every ray: hits that a mesh's
    /// [`HitFilter`] gives a coverage below 1 are passed (see [`CandidateHit::covered_only`]).
    pub fn intersect_covered(&self, ray: &Ray) -> Option<Hit> {
        self.intersect_as(ray, true)
    }

    fn intersect_as(&self, ray: &Ray, covered_only: bool) -> Option<Hit> {
        let mut rh = sys::RTCRayHit {
            ray: raw_ray(ray, covered_only),
            hit: empty_hit(),
        };
        #[cfg(embree3)]
        {
            let mut ctx = intersect_context();
            // SAFETY: committed scene, initialised context and a 16-byte aligned RTCRayHit
            // (bindgen keeps RTC_ALIGN(16)).
            unsafe { sys::rtcIntersect1(self.top, &mut ctx, &mut rh) };
        }
        #[cfg(embree4)]
        // SAFETY: committed scene, an aligned RTCRayHit; null arguments mean defaults.
        unsafe {
            sys::rtcIntersect1(self.top, &mut rh, ptr::null_mut())
        };
        (rh.hit.geomID != INVALID_ID).then(|| Hit {
            t: rh.ray.tfar,
            instance: hit_instance(rh.hit.instID[0], rh.hit.geomID),
            prim: rh.hit.primID,
            u: rh.hit.u,
            v: rh.hit.v,
        })
    }

    /// True when something blocks `ray` within `[tnear, tfar]`.
    pub fn occluded(&self, ray: &Ray) -> bool {
        let mut r = raw_ray(ray, false);
        #[cfg(embree3)]
        {
            let mut ctx = intersect_context();
            // SAFETY: committed scene, initialised context, aligned RTCRay.
            unsafe { sys::rtcOccluded1(self.top, &mut ctx, &mut r) };
        }
        #[cfg(embree4)]
        // SAFETY: committed scene, aligned RTCRay; null arguments mean defaults.
        unsafe {
            sys::rtcOccluded1(self.top, &mut r, ptr::null_mut())
        };
        // Embree sets tfar to -inf for an occluded ray.
        r.tfar == f32::NEG_INFINITY
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A unit quad in the z = 0 plane, two triangles, facing +z.
    fn quad() -> (Vec<Vec3>, Vec<[u32; 3]>) {
        (
            vec![
                Vec3::new(-0.5, -0.5, 0.0),
                Vec3::new(0.5, -0.5, 0.0),
                Vec3::new(0.5, 0.5, 0.0),
                Vec3::new(-0.5, 0.5, 0.0),
            ],
            vec![[0, 1, 2], [0, 2, 3]],
        )
    }

    fn two_quads() -> TraceScene {
        let dev = Device::new().expect("device");
        let mut b = SceneBuilder::new(&dev).expect("builder");
        let (p, i) = quad();
        let m = b.add_mesh(&p, &i, None).expect("mesh");
        b.add_instance(m, &Affine3A::IDENTITY).expect("instance 0");
        b.add_instance(m, &Affine3A::from_translation(Vec3::new(0.0, 0.0, -2.0)))
            .expect("instance 1");
        b.commit().expect("commit")
    }

    #[test]
    fn version_matches_build() {
        let dev = Device::new().expect("device");
        let v = dev.version();
        assert!(v.starts_with(&format!("{EMBREE_MAJOR}.")), "{v}");
    }

    #[test]
    fn closest_hit_and_instances() {
        let s = two_quads();
        let down = Ray::new(Vec3::new(0.1, 0.2, 5.0), Vec3::NEG_Z, f32::INFINITY);
        let h = s.intersect(&down).expect("hit");
        assert_eq!(h.instance, 0);
        assert!((h.t - 5.0).abs() < 1e-5, "t = {}", h.t);
        // Start between the quads: the instanced copy at z = -2 is hit.
        let mid = Ray::new(Vec3::new(0.1, 0.2, -1.0), Vec3::NEG_Z, f32::INFINITY);
        let h = s.intersect(&mid).expect("hit");
        assert_eq!(h.instance, 1);
        assert!((h.t - 1.0).abs() < 1e-5);
        // Barycentrics reproduce the hit point on triangle `prim`.
        let (p, i) = quad();
        let t = i[h.prim as usize];
        let pt =
            p[t[0] as usize] * (1.0 - h.u - h.v) + p[t[1] as usize] * h.u + p[t[2] as usize] * h.v;
        assert!((pt - Vec3::new(0.1, 0.2, 0.0)).length() < 1e-5, "{pt}");
        // Misses.
        let away = Ray::new(Vec3::new(0.1, 0.2, 5.0), Vec3::Z, f32::INFINITY);
        assert_eq!(s.intersect(&away), None);
        let short = Ray::new(Vec3::new(0.1, 0.2, 5.0), Vec3::NEG_Z, 4.0);
        assert_eq!(s.intersect(&short), None);
    }

    #[test]
    fn occlusion_respects_segment() {
        let s = two_quads();
        let o = Vec3::new(0.0, 0.1, 1.0);
        assert!(s.occluded(&Ray::new(o, Vec3::NEG_Z, 2.0)));
        assert!(!s.occluded(&Ray::new(o, Vec3::NEG_Z, 0.5)));
        assert!(!s.occluded(&Ray::new(o, Vec3::X, f32::INFINITY)));
    }

    /// Keeps hits on triangle 1 only.
    struct KeepTriangle1;

    impl HitFilter for KeepTriangle1 {
        fn is_opaque(&self, hit: &CandidateHit) -> bool {
            assert!((0.0..1.0).contains(&hit.u_random));
            hit.prim == 1
        }
    }

    /// A filter that panics: the panic must not cross into Embree, and the hit is kept.
    struct Panics;

    impl HitFilter for Panics {
        fn is_opaque(&self, _: &CandidateHit) -> bool {
            panic!("a filter that panics")
        }
    }

    #[test]
    fn filters_decide_closest_and_any_hits_through_instances() {
        let dev = Device::new().expect("device");
        let mut b = SceneBuilder::new(&dev).expect("builder");
        let (p, i) = quad();
        // Triangle 0 is the lower right half (x > y), triangle 1 the upper left.
        let filtered = b
            .add_mesh(&p, &i, Some(Box::new(KeepTriangle1)))
            .expect("mesh");
        let plain = b.add_mesh(&p, &i, None).expect("mesh");
        b.add_instance(filtered, &Affine3A::IDENTITY).expect("0");
        b.add_instance(
            plain,
            &Affine3A::from_translation(Vec3::new(0.0, 0.0, -2.0)),
        )
        .expect("1");
        b.add_instance(
            filtered,
            &Affine3A::from_translation(Vec3::new(0.0, 0.0, -4.0)),
        )
        .expect("2");
        let s = b.commit().expect("commit");
        // Over triangle 1 the first quad stops the ray.
        let h = s
            .intersect(&Ray::new(
                Vec3::new(-0.2, 0.2, 5.0),
                Vec3::NEG_Z,
                f32::INFINITY,
            ))
            .expect("hit");
        assert_eq!((h.instance, h.prim), (0, 1));
        // Over triangle 0 the ray passes through the filtered quad and stops at the plain one.
        let through = Ray::new(Vec3::new(0.2, -0.2, 5.0), Vec3::NEG_Z, f32::INFINITY);
        let h = s.intersect(&through).expect("hit");
        assert_eq!((h.instance, h.prim), (1, 0));
        assert!((h.t - 7.0).abs() < 1e-5, "t = {}", h.t);
        // Occlusion agrees: the segment down to z = -1 is free over triangle 0, blocked over 1.
        assert!(!s.occluded(&Ray::new(Vec3::new(0.2, -0.2, 5.0), Vec3::NEG_Z, 6.0)));
        assert!(s.occluded(&Ray::new(Vec3::new(-0.2, 0.2, 5.0), Vec3::NEG_Z, 6.0)));
        // Below the plain quad only the filtered copy (instance 2) remains: free over triangle 0.
        let below = Ray::new(Vec3::new(0.2, -0.2, -3.0), Vec3::NEG_Z, f32::INFINITY);
        assert_eq!(s.intersect(&below), None);
        assert!(!s.occluded(&below));
    }

    /// Keeps hits on instance 2 only.
    struct KeepInstance2;

    impl HitFilter for KeepInstance2 {
        fn is_opaque(&self, hit: &CandidateHit) -> bool {
            hit.instance == 2
        }
    }

    #[test]
    fn placed_meshes_are_numbered_with_instances_and_filtered() {
        let dev = Device::new().expect("device");
        let mut b = SceneBuilder::new(&dev).expect("builder");
        let (p, i) = quad();
        let m = b.add_mesh(&p, &i, None).expect("mesh");
        b.add_instance(m, &Affine3A::IDENTITY).expect("instance 0");
        let below: Vec<Vec3> = p.iter().map(|&v| v - Vec3::new(0.0, 0.0, 2.0)).collect();
        let placed = b.add_placed_mesh(&below, &i, None).expect("placed 1");
        let lower: Vec<Vec3> = p.iter().map(|&v| v - Vec3::new(0.0, 0.0, 4.0)).collect();
        let filtered = b
            .add_placed_mesh(&lower, &i, Some(Box::new(KeepInstance2)))
            .expect("placed 2");
        let lowest: Vec<Vec3> = p.iter().map(|&v| v - Vec3::new(0.0, 0.0, 6.0)).collect();
        let rejected = b
            .add_placed_mesh(&lowest, &i, Some(Box::new(KeepInstance2)))
            .expect("placed 3");
        assert_eq!((placed, filtered, rejected), (1, 2, 3));
        let s = b.commit().expect("commit");
        let at = |z: f32| {
            s.intersect(&Ray::new(
                Vec3::new(0.1, 0.2, z),
                Vec3::NEG_Z,
                f32::INFINITY,
            ))
        };
        assert_eq!(at(1.0).map(|h| h.instance), Some(0));
        let h = at(-1.0).expect("placed mesh hit");
        assert_eq!(h.instance, 1);
        assert!((h.t - 1.0).abs() < 1e-5, "t = {}", h.t);
        // The placed mesh's barycentrics are those of its own triangle.
        let t = i[h.prim as usize];
        let pt = below[t[0] as usize] * (1.0 - h.u - h.v)
            + below[t[1] as usize] * h.u
            + below[t[2] as usize] * h.v;
        assert!((pt - Vec3::new(0.1, 0.2, -2.0)).length() < 1e-5, "{pt}");
        // The filter sees instance 2 (kept) and instance 3 (rejected: the ray passes it).
        assert_eq!(at(-3.0).map(|h| h.instance), Some(2));
        assert_eq!(at(-5.0), None);
        assert!(!s.occluded(&Ray::new(
            Vec3::new(0.1, 0.2, -5.0),
            Vec3::NEG_Z,
            f32::INFINITY
        )));
    }

    #[test]
    fn a_panicking_filter_keeps_the_hit() {
        let dev = Device::new().expect("device");
        let mut b = SceneBuilder::new(&dev).expect("builder");
        let (p, i) = quad();
        let m = b.add_mesh(&p, &i, Some(Box::new(Panics))).expect("mesh");
        b.add_instance(m, &Affine3A::IDENTITY).expect("instance");
        let s = b.commit().expect("commit");
        let ray = Ray::new(Vec3::new(0.1, 0.2, 1.0), Vec3::NEG_Z, f32::INFINITY);
        assert!(s.intersect(&ray).is_some());
        assert!(s.occluded(&ray));
    }

    #[test]
    fn bad_index_is_an_error() {
        let dev = Device::new().expect("device");
        let mut b = SceneBuilder::new(&dev).expect("builder");
        let (p, _) = quad();
        assert!(b.add_mesh(&p, &[[0, 1, 7]], None).is_err());
    }

    #[test]
    fn empty_scene_traces() {
        let dev = Device::new().expect("device");
        let s = SceneBuilder::new(&dev)
            .expect("builder")
            .commit()
            .expect("commit");
        assert_eq!(
            s.intersect(&Ray::new(Vec3::ZERO, Vec3::X, f32::INFINITY)),
            None
        );
        assert!(!s.occluded(&Ray::new(Vec3::ZERO, Vec3::X, f32::INFINITY)));
    }
}
