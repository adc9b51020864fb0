//! The C ABI (`include/restir.h`, generated from this module by cbindgen): opaque handles with
//! `_new`/`_free` pairs, a `#[repr(C)]` result enum with stable values, every exported body
//! inside a panic boundary, and out-parameters written only on success.
//!
//! - `restir_context`: holds the last error message of the calls made with it.
//! - `restir_scene`: a scene made ready to render (loaded from a glTF file or buffer, or
//!   built from arrays); see `scene`.
//! - `restir_render_settings`: size, budget, seed, integrator, AOVs, environment light,
//!   emitter sampling; see `render`, and for the ReSTIR options `restir_di_settings` and
//!   `restir_gi_settings` in `restir_settings`.
//! - `restir_render_result`: a finished render's layers and counters; see `result`.
//!
//! Versioning: every struct the caller passes only grows by appending fields, and says which
//! version it is by its size ([`Versioned`]): a struct of an older version is read over the
//! defaults of the fields appended since; one larger than this library's is
//! `RESTIR_UNSUPPORTED` (a header newer than the library).
//!
//! Every function that can fail returns a `restir_result` and, when given a context, stores a
//! one-line message there (`restir_context_last_error`). A panic inside the library is caught
//! at the boundary and reported as `restir_result::RESTIR_PANIC` with its message.

#![allow(non_camel_case_types)]

pub mod render;
pub mod restir_settings;
pub mod result;
pub mod scene;

use std::ffi::{c_char, c_int, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;

use crate::integrators::RenderPool;

pub use render::{
    restir_emitter_sampling, restir_integrator, restir_light_sampler, restir_progress_fn,
    restir_render_settings, restir_render_settings_default, restir_render_settings_init,
    restir_render_to_buffer, restir_render_to_exr, restir_sampler,
};
pub use restir_settings::{
    restir_bias_correction, restir_bsdf_strategy, restir_di_settings, restir_di_settings_init,
    restir_gi_settings, restir_gi_settings_init,
};
pub use result::{
    restir_render, restir_render_result, restir_render_result_copy_layer,
    restir_render_result_free, restir_render_result_layer, restir_render_result_layer_count,
    restir_render_result_stats, restir_render_result_write_exr, restir_render_stats,
};
pub use scene::{
    restir_alpha_mode, restir_camera, restir_light_kind, restir_material, restir_material_init,
    restir_punctual_light, restir_scene, restir_scene_desc, restir_scene_free,
    restir_scene_from_arrays, restir_scene_load_file, restir_scene_load_memory,
};

/// The result of every fallible C API call. The values are stable across versions: new codes
/// are only ever appended.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[allow(clippy::enum_variant_names)]
pub enum restir_result {
    /// Success.
    RESTIR_OK = 0,
    /// A required pointer argument was NULL.
    RESTIR_NULL_ARGUMENT = 1,
    /// An argument or a settings/description field is out of range or inconsistent.
    RESTIR_INVALID_ARGUMENT = 2,
    /// The caller's output buffer holds fewer floats than the image needs.
    RESTIR_BUFFER_TOO_SMALL = 3,
    /// A file could not be read or written.
    RESTIR_IO_ERROR = 4,
    /// A scene file or buffer is not valid glTF 2.0 (or has invalid data), or an environment
    /// map file is not a valid map.
    RESTIR_PARSE_ERROR = 5,
    /// The request needs a feature this build does not have.
    RESTIR_UNSUPPORTED = 6,
    /// The scene could not be made ready to render (ray-tracing structure).
    RESTIR_SCENE_ERROR = 7,
    /// The render itself failed (e.g. its threads could not start).
    RESTIR_RENDER_ERROR = 8,
    /// The progress callback asked to stop; nothing was written.
    RESTIR_CANCELLED = 9,
    /// The context or scene is already rendering.
    RESTIR_BUSY = 10,
    /// The library panicked (a bug); the message says where.
    RESTIR_PANIC = 11,
}

impl restir_result {
    /// Every code, in value order.
    pub const ALL: [restir_result; 12] = [
        restir_result::RESTIR_OK,
        restir_result::RESTIR_NULL_ARGUMENT,
        restir_result::RESTIR_INVALID_ARGUMENT,
        restir_result::RESTIR_BUFFER_TOO_SMALL,
        restir_result::RESTIR_IO_ERROR,
        restir_result::RESTIR_PARSE_ERROR,
        restir_result::RESTIR_UNSUPPORTED,
        restir_result::RESTIR_SCENE_ERROR,
        restir_result::RESTIR_RENDER_ERROR,
        restir_result::RESTIR_CANCELLED,
        restir_result::RESTIR_BUSY,
        restir_result::RESTIR_PANIC,
    ];

    /// The code's name as a nul-terminated static string, e.g. `"RESTIR_OK"`.
    fn name_cstr(self) -> &'static CStr {
        match self {
            restir_result::RESTIR_OK => c"RESTIR_OK",
            restir_result::RESTIR_NULL_ARGUMENT => c"RESTIR_NULL_ARGUMENT",
            restir_result::RESTIR_INVALID_ARGUMENT => c"RESTIR_INVALID_ARGUMENT",
            restir_result::RESTIR_BUFFER_TOO_SMALL => c"RESTIR_BUFFER_TOO_SMALL",
            restir_result::RESTIR_IO_ERROR => c"RESTIR_IO_ERROR",
            restir_result::RESTIR_PARSE_ERROR => c"RESTIR_PARSE_ERROR",
            restir_result::RESTIR_UNSUPPORTED => c"RESTIR_UNSUPPORTED",
            restir_result::RESTIR_SCENE_ERROR => c"RESTIR_SCENE_ERROR",
            restir_result::RESTIR_RENDER_ERROR => c"RESTIR_RENDER_ERROR",
            restir_result::RESTIR_CANCELLED => c"RESTIR_CANCELLED",
            restir_result::RESTIR_BUSY => c"RESTIR_BUSY",
            restir_result::RESTIR_PANIC => c"RESTIR_PANIC",
        }
    }
}

/// Why a C API call failed; each variant maps to one `restir_result`.
#[derive(Debug, thiserror::Error)]
pub enum CapiError {
    /// A required pointer was NULL.
    #[error("`{0}` is NULL")]
    NullArgument(&'static str),
    /// An argument is out of range.
    #[error("{0}")]
    InvalidArgument(String),
    /// The output buffer is too small.
    #[error(
        "the buffer holds {got} floats, the image needs {needed} (width x height x {per_pixel})"
    )]
    BufferTooSmall {
        /// Floats needed.
        needed: usize,
        /// Floats given.
        got: usize,
        /// Floats per pixel.
        per_pixel: usize,
    },
    /// Reading or writing a file failed.
    #[error("{0}")]
    Io(String),
    /// A scene does not parse or validate.
    #[error("{0}")]
    Parse(String),
    /// A feature this build does not have.
    #[error("{0}")]
    Unsupported(String),
    /// Building the ray-tracing structure failed.
    #[error("{0}")]
    Scene(String),
    /// The render failed.
    #[error("{0}")]
    Render(String),
    /// The progress callback cancelled the render.
    #[error("the render was cancelled by the progress callback after {iterations} iterations")]
    Cancelled {
        /// Iterations done before the stop.
        iterations: u32,
    },
    /// A render is already running on this context or scene.
    #[error("the {0} is already rendering (one render at a time per context and per scene)")]
    Busy(&'static str),
}

impl CapiError {
    /// The result code of this error.
    pub fn code(&self) -> restir_result {
        match self {
            CapiError::NullArgument(_) => restir_result::RESTIR_NULL_ARGUMENT,
            CapiError::InvalidArgument(_) => restir_result::RESTIR_INVALID_ARGUMENT,
            CapiError::BufferTooSmall { .. } => restir_result::RESTIR_BUFFER_TOO_SMALL,
            CapiError::Io(_) => restir_result::RESTIR_IO_ERROR,
            CapiError::Parse(_) => restir_result::RESTIR_PARSE_ERROR,
            CapiError::Unsupported(_) => restir_result::RESTIR_UNSUPPORTED,
            CapiError::Scene(_) => restir_result::RESTIR_SCENE_ERROR,
            CapiError::Render(_) => restir_result::RESTIR_RENDER_ERROR,
            CapiError::Cancelled { .. } => restir_result::RESTIR_CANCELLED,
            CapiError::Busy(_) => restir_result::RESTIR_BUSY,
        }
    }
}

/// A library context: holds the message of the last failed call made with it. Create with
/// `restir_context_new`, free with `restir_context_free`.
pub struct restir_context {
    /// The last error message ("" after a successful call).
    last_error: Mutex<CString>,
    /// Set while a render with this context runs.
    rendering: AtomicBool,
    /// The render threads, kept across renders and rebuilt only when a render asks for another
    /// thread count; joined when the context is freed.
    pool: Mutex<Option<RenderPool>>,
}

impl restir_context {
    fn new() -> restir_context {
        restir_context {
            last_error: Mutex::new(CString::default()),
            rendering: AtomicBool::new(false),
            pool: Mutex::new(None),
        }
    }

    /// Runs `f` with the context's pool of `threads` threads (0: every core), starting it, or
    /// restarting it with the new count, first.
    fn with_pool<R>(
        &self,
        threads: usize,
        f: impl FnOnce(&RenderPool) -> R,
    ) -> Result<R, crate::integrators::RenderError> {
        let mut guard = self.pool.lock().unwrap_or_else(|p| p.into_inner());
        let pool = match guard.take() {
            Some(pool) if pool.requested_threads() == threads => pool,
            old => {
                // The old pool's threads are joined before the new ones start.
                drop(old);
                RenderPool::new(threads)?
            }
        };
        let out = f(&pool);
        *guard = Some(pool);
        Ok(out)
    }

    /// Stores `message` as the last error (interior nul bytes become spaces).
    fn set_error(&self, message: &str) {
        let text = CString::new(message.replace('\0', " ")).unwrap_or_default();
        // A poisoned lock only means a panic happened while it was held; the string is intact.
        let mut guard = self.last_error.lock().unwrap_or_else(|p| p.into_inner());
        *guard = text;
    }

    /// Marks the context as rendering; `Busy` if it already is. The flag clears on drop.
    fn begin_render(&self) -> Result<BusyGuard<'_>, CapiError> {
        BusyGuard::acquire(&self.rendering, "context")
    }
}

/// Holds a "rendering" flag set; clears it when dropped.
struct BusyGuard<'a>(&'a AtomicBool);

impl<'a> BusyGuard<'a> {
    fn acquire(flag: &'a AtomicBool, what: &'static str) -> Result<BusyGuard<'a>, CapiError> {
        flag.compare_exchange(false, true, Ordering::Acquire, Ordering::Relaxed)
            .map(|_| BusyGuard(flag))
            .map_err(|_| CapiError::Busy(what))
    }
}

impl Drop for BusyGuard<'_> {
    fn drop(&mut self) {
        self.0.store(false, Ordering::Release);
    }
}

/// The text of a panic payload.
fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown panic payload".to_string()
    }
}

/// The panic boundary of every fallible exported function: runs `body`, maps its error to a
/// code, turns a panic into `restir_result::RESTIR_PANIC`, and records the message (or ""
/// on success) in the context. A NULL context gives `restir_result::RESTIR_NULL_ARGUMENT`
/// with no message stored anywhere.
fn boundary(
    ctx: Option<&restir_context>,
    body: impl FnOnce(&restir_context) -> Result<(), CapiError>,
) -> restir_result {
    let Some(ctx) = ctx else {
        return restir_result::RESTIR_NULL_ARGUMENT;
    };
    let outcome = catch_unwind(AssertUnwindSafe(|| body(ctx)));
    match outcome {
        Ok(Ok(())) => {
            ctx.set_error("");
            restir_result::RESTIR_OK
        }
        Ok(Err(e)) => {
            ctx.set_error(&e.to_string());
            e.code()
        }
        Err(payload) => {
            ctx.set_error(&format!(
                "internal panic (a bug in restir): {}",
                panic_message(payload.as_ref())
            ));
            restir_result::RESTIR_PANIC
        }
    }
}

/// The panic boundary of the exported functions that cannot report an error (`_free`,
/// queries): runs `body`, returning `fallback` if it panics.
fn boundary_infallible<T>(fallback: T, body: impl FnOnce() -> T) -> T {
    catch_unwind(AssertUnwindSafe(body)).unwrap_or(fallback)
}

/// A C struct that only ever grows by appending fields: each size it has had is a version, and
/// a caller's struct of an older version is read over the defaults of the fields appended since.
pub(crate) trait Versioned: Copy {
    /// The struct's C name, for messages.
    const NAME: &'static str;
    /// The size in bytes of every version, oldest first; the last is `size_of::<Self>()`.
    const SIZES: &'static [usize];
    /// Every field's default (for the fields an older caller's struct ends before).
    fn defaults() -> Self;
}

/// Checks that `size`, the value of `what`, is the size of a version of `T`: a larger one is
/// `Unsupported` (the caller's header is newer than this library), any other an invalid
/// argument.
fn check_version<T: Versioned>(size: usize, what: &str) -> Result<(), CapiError> {
    let ours = std::mem::size_of::<T>();
    debug_assert_eq!(T::SIZES.last(), Some(&ours));
    if T::SIZES.contains(&size) {
        Ok(())
    } else if size > ours {
        Err(CapiError::Unsupported(format!(
            "{what} {size} is larger than this library's sizeof({}) = {ours}: the header is \
             newer than the library",
            T::NAME
        )))
    } else {
        Err(CapiError::InvalidArgument(format!(
            "{what} {size} is not the size of any version of {} (one of {:?}); set it to \
             sizeof({})",
            T::NAME,
            T::SIZES,
            T::NAME
        )))
    }
}

/// Reads a caller's `T` of `size` bytes (a version size, checked): its bytes over the defaults.
///
/// # Safety
/// `p` must be non-null and point to `size` readable bytes holding a `T` of that version.
unsafe fn read_versioned<T: Versioned>(
    p: *const T,
    size: usize,
    what: &str,
) -> Result<T, CapiError> {
    check_version::<T>(size, what)?;
    let mut value = T::defaults();
    // SAFETY: `size` bytes are readable at `p` by the caller's contract, `value` has at least
    // `size` writable bytes (checked: `size` is at most `size_of::<T>()`), the two do not
    // overlap, and every field within a version's size takes any bit pattern a C caller's
    // struct of that version holds (integers, floats and raw pointers).
    unsafe {
        std::ptr::copy_nonoverlapping(p.cast::<u8>(), (&mut value as *mut T).cast::<u8>(), size)
    };
    Ok(value)
}

/// Reads a caller's `T` whose first field is its `struct_size` (a `u32`).
///
/// # Safety
/// `p` must be non-null and point to at least `struct_size` readable bytes of a `T`.
unsafe fn read_sized<T: Versioned>(p: *const T) -> Result<T, CapiError> {
    // SAFETY: non-null; the first field is always readable by the caller's contract.
    let size = unsafe { p.cast::<u32>().read_unaligned() } as usize;
    // SAFETY: `size` bytes are readable by the caller's contract.
    unsafe { read_versioned(p, size, &format!("{}.struct_size", T::NAME)) }
}

/// Writes the first `size` bytes of `value` (a version of `T`, checked) to the caller's `p`.
///
/// # Safety
/// `p` must be non-null and point to `size` writable bytes.
unsafe fn write_versioned<T: Versioned>(
    p: *mut T,
    size: usize,
    value: T,
    what: &str,
) -> Result<(), CapiError> {
    check_version::<T>(size, what)?;
    // SAFETY: `size` (at most `size_of::<T>()`) bytes of `value` are readable, `size` bytes at
    // `p` writable by the caller's contract, and they do not overlap.
    unsafe {
        std::ptr::copy_nonoverlapping((&value as *const T).cast::<u8>(), p.cast::<u8>(), size)
    };
    Ok(())
}

/// [`write_versioned`], then `size` into the leading `u32` `struct_size` field of `*p`.
///
/// # Safety
/// `p` must be non-null and point to `size` writable bytes.
unsafe fn write_sized<T: Versioned>(
    p: *mut T,
    size: usize,
    value: T,
    what: &str,
) -> Result<(), CapiError> {
    // SAFETY: as the caller's contract.
    unsafe { write_versioned(p, size, value, what) }?;
    let size_field = u32::try_from(size).expect("a version size fits in u32");
    // SAFETY: the leading `u32` lies within every version, writable by the caller's contract.
    unsafe { p.cast::<u32>().write_unaligned(size_field) };
    Ok(())
}

/// The body of the `_init` functions: fills the first `size` bytes of the caller's `*p` with
/// the defaults and sets its `struct_size`; returns the code (there is no context for a
/// message).
///
/// # Safety
/// `p` must be NULL or point to `size` writable bytes.
unsafe fn init_struct<T: Versioned>(p: *mut T, size: usize) -> restir_result {
    if p.is_null() {
        return restir_result::RESTIR_NULL_ARGUMENT;
    }
    boundary_infallible(restir_result::RESTIR_PANIC, || {
        // SAFETY: non-null, `size` writable bytes by the caller's contract.
        match unsafe { write_sized(p, size, T::defaults(), "struct_size") } {
            Ok(()) => restir_result::RESTIR_OK,
            Err(e) => e.code(),
        }
    })
}

/// A nul-terminated C string argument as UTF-8.
///
/// # Safety
/// `p` must be NULL or point to a nul-terminated string that stays valid for `'a`.
unsafe fn c_str_arg<'a>(p: *const c_char, name: &'static str) -> Result<&'a str, CapiError> {
    if p.is_null() {
        return Err(CapiError::NullArgument(name));
    }
    // SAFETY: non-null and nul-terminated by the caller's contract.
    let s = unsafe { CStr::from_ptr(p) };
    s.to_str()
        .map_err(|_| CapiError::InvalidArgument(format!("`{name}` is not valid UTF-8")))
}

/// A slice of `len` elements at `p`, checking for NULL (allowed only when `len` is 0) and for a
/// byte size that overflows.
///
/// # Safety
/// When `len > 0`, `p` must point to `len` initialised, properly aligned elements that stay
/// valid and unmodified for `'a`.
unsafe fn slice_arg<'a, T>(
    p: *const T,
    len: usize,
    name: &'static str,
) -> Result<&'a [T], CapiError> {
    if len == 0 {
        return Ok(&[]);
    }
    if p.is_null() {
        return Err(CapiError::NullArgument(name));
    }
    let fits = len
        .checked_mul(std::mem::size_of::<T>().max(1))
        .is_some_and(|bytes| bytes <= isize::MAX as usize);
    if !fits {
        return Err(CapiError::InvalidArgument(format!(
            "`{name}`: {len} elements overflow the address space"
        )));
    }
    if (p as usize) % std::mem::align_of::<T>() != 0 {
        return Err(CapiError::InvalidArgument(format!(
            "`{name}` is not aligned to {} bytes",
            std::mem::align_of::<T>()
        )));
    }
    // SAFETY: non-null, aligned, size checked above; validity for `len` elements is the
    // caller's contract.
    Ok(unsafe { std::slice::from_raw_parts(p, len) })
}

/// Creates a context and writes it to `*out_ctx`.
///
/// Ownership: the caller owns the new context and frees it with `restir_context_free`.
/// Thread safety: may be called from any thread.
///
/// # Safety
/// `out_ctx` must be NULL or point to writable storage for one pointer.
#[no_mangle]
pub unsafe extern "C" fn restir_context_new(out_ctx: *mut *mut restir_context) -> restir_result {
    if out_ctx.is_null() {
        return restir_result::RESTIR_NULL_ARGUMENT;
    }
    match catch_unwind(|| Box::into_raw(Box::new(restir_context::new()))) {
        Ok(ctx) => {
            // SAFETY: `out_ctx` is non-null and writable by the caller's contract.
            unsafe { out_ctx.write(ctx) };
            restir_result::RESTIR_OK
        }
        Err(_) => restir_result::RESTIR_PANIC,
    }
}

/// Frees a context from `restir_context_new`, and with it the render threads the context kept
/// (they have exited when this returns). NULL is ignored.
///
/// Thread safety: no other call may use the context during or after this call; in particular
/// not while a render with it is running.
///
/// # Safety
/// `ctx` must be NULL or a context from `restir_context_new` not yet freed.
#[no_mangle]
pub unsafe extern "C" fn restir_context_free(ctx: *mut restir_context) {
    if ctx.is_null() {
        return;
    }
    boundary_infallible((), || {
        // SAFETY: `ctx` came from `Box::into_raw` in `restir_context_new` and is freed once.
        drop(unsafe { Box::from_raw(ctx) });
    });
}

/// The message of the last call made with `ctx`: "" after a success, one line of text after a
/// failure. NULL when `ctx` is NULL.
///
/// Ownership: the string belongs to the context; do not free it. It stays valid until the next
/// call that uses this context (from any thread) or until the context is freed; copy it to keep
/// it. Thread safety: safe to call from any thread, but read it from the thread that made the
/// failing call before that thread or another makes a new call with the same context.
///
/// # Safety
/// `ctx` must be NULL or a live context from `restir_context_new`.
#[no_mangle]
pub unsafe extern "C" fn restir_context_last_error(ctx: *const restir_context) -> *const c_char {
    // SAFETY: NULL or a live context by the caller's contract.
    let Some(ctx) = (unsafe { ctx.as_ref() }) else {
        return std::ptr::null();
    };
    boundary_infallible(std::ptr::null(), || {
        let guard = ctx.last_error.lock().unwrap_or_else(|p| p.into_inner());
        // The CString's heap buffer does not move until it is replaced by the next call.
        guard.as_ptr()
    })
}

/// The name of a result code (e.g. "RESTIR_BUSY"), or "RESTIR_UNKNOWN_RESULT" for a value that
/// is not a code.
///
/// Ownership: a static string; do not free it. Thread safety: may be called from any thread.
#[no_mangle]
pub extern "C" fn restir_result_name(code: c_int) -> *const c_char {
    restir_result::ALL
        .iter()
        .find(|r| **r as c_int == code)
        .map_or(c"RESTIR_UNKNOWN_RESULT".as_ptr(), |r| {
            r.name_cstr().as_ptr()
        })
}

/// The library version as a nul-terminated string ("MAJOR.MINOR.PATCH").
const VERSION: &CStr =
    match CStr::from_bytes_with_nul(concat!(env!("CARGO_PKG_VERSION"), "\0").as_bytes()) {
        Ok(s) => s,
        Err(_) => panic!("the package version contains a nul byte"),
    };

/// Parses a decimal version component at compile time.
const fn parse_u32(s: &str) -> u32 {
    let bytes = s.as_bytes();
    let mut value = 0u32;
    let mut i = 0;
    while i < bytes.len() {
        assert!(
            bytes[i].is_ascii_digit(),
            "version component is not a number"
        );
        value = value * 10 + (bytes[i] - b'0') as u32;
        i += 1;
    }
    value
}

/// The library version string, "MAJOR.MINOR.PATCH" (e.g. "0.1.0").
///
/// Ownership: a static string; do not free it. Thread safety: may be called from any thread.
#[no_mangle]
pub extern "C" fn restir_version() -> *const c_char {
    VERSION.as_ptr()
}

/// The library's major version number.
///
/// Thread safety: may be called from any thread.
#[no_mangle]
pub extern "C" fn restir_version_major() -> u32 {
    const { parse_u32(env!("CARGO_PKG_VERSION_MAJOR")) }
}

/// The library's minor version number.
///
/// Thread safety: may be called from any thread.
#[no_mangle]
pub extern "C" fn restir_version_minor() -> u32 {
    const { parse_u32(env!("CARGO_PKG_VERSION_MINOR")) }
}

/// The library's patch version number.
///
/// Thread safety: may be called from any thread.
#[no_mangle]
pub extern "C" fn restir_version_patch() -> u32 {
    const { parse_u32(env!("CARGO_PKG_VERSION_PATCH")) }
}

#[cfg(test)]
mod tests;
