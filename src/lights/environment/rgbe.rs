//! A strict reader of Radiance RGBE (`.hdr`) files: the `#?` signature, header lines up to a
//! blank line (a `FORMAT` other than `32-bit_rle_rgbe` is refused; `EXPOSURE` and the other
//! variables are ignored, as most readers do), the resolution line `-Y height +X width` (the
//! standard top-to-bottom, left-to-right orientation; others are refused), then one scanline
//! per row, either flat (4 bytes a pixel) or adaptive run-length encoded (the `2 2 hi lo`
//! scanline header, each of the four components encoded in turn). The older run-length scheme
//! (`1 1 1 n` pixels) is refused. A pixel `(r, g, b, e)` is `(c + 0.5) · 2^(e − 136)` per channel
//! (0 when `e = 0`), as Radiance's own reader decodes it.

use glam::Vec3;

use super::{check_size, MAX_SIDE};

/// Longest header accepted, in bytes.
const MAX_HEADER: usize = 64 * 1024;

/// Decodes a whole `.hdr` file: `(width, height, texels)` row-major from the top row, or the
/// reason it is not a valid one.
pub(super) fn decode(bytes: &[u8]) -> Result<(u32, u32, Vec<Vec3>), String> {
    let mut at = 0usize;
    let line = |at: &mut usize| -> Result<String, String> {
        let rest = &bytes[*at..];
        let end = rest
            .iter()
            .take(MAX_HEADER)
            .position(|&b| b == b'\n')
            .ok_or_else(|| {
                if rest.len() < MAX_HEADER {
                    "truncated header (no end of line)".to_string()
                } else {
                    format!("header line longer than {MAX_HEADER} bytes")
                }
            })?;
        *at += end + 1;
        Ok(String::from_utf8_lossy(&rest[..end])
            .trim_end_matches('\r')
            .to_string())
    };
    let first = line(&mut at)?;
    if !first.starts_with("#?") {
        return Err("not a Radiance HDR file (it does not start with #?)".into());
    }
    loop {
        if at > MAX_HEADER {
            return Err(format!("header longer than {MAX_HEADER} bytes"));
        }
        let l = line(&mut at)?;
        if l.is_empty() {
            break;
        }
        if let Some(format) = l.strip_prefix("FORMAT=") {
            if format.trim() != "32-bit_rle_rgbe" {
                return Err(format!(
                    "unsupported FORMAT {} (expected 32-bit_rle_rgbe)",
                    format.trim()
                ));
            }
        }
    }
    let resolution = line(&mut at)?;
    let (width, height) = parse_resolution(&resolution)?;
    check_size(width, height)?;
    let (w, h) = (width as usize, height as usize);
    // The fewest bytes a scanline can take: 4 + 2 per run of 127 per component when run-length
    // encoded, 4 a pixel when flat.
    let shortest_line = if (8..=0x7fff).contains(&w) {
        (4 + 8 * w.div_ceil(127)).min(4 * w)
    } else {
        4 * w
    };
    let data = &bytes[at..];
    if (data.len() as u64) < shortest_line as u64 * h as u64 {
        return Err(format!(
            "truncated: {} bytes of pixel data, a {width}x{height} image needs at least {}",
            data.len(),
            shortest_line as u64 * h as u64
        ));
    }
    let mut texels = Vec::with_capacity(w * h);
    let mut reader = Reader { data, at: 0 };
    let mut line_rgbe = vec![[0u8; 4]; w];
    for y in 0..h {
        reader
            .scanline(&mut line_rgbe)
            .map_err(|e| format!("scanline {y}: {e}"))?;
        texels.extend(line_rgbe.iter().map(|&p| rgbe_to_rgb(p)));
    }
    Ok((width, height, texels))
}

/// `-Y height +X width` → `(width, height)`.
fn parse_resolution(line: &str) -> Result<(u32, u32), String> {
    let parts: Vec<&str> = line.split_whitespace().collect();
    let number = |s: &str| -> Result<u32, String> {
        s.parse::<u64>()
            .ok()
            .filter(|&n| n <= MAX_SIDE as u64)
            .map(|n| n as u32)
            .ok_or_else(|| {
                format!("bad size {s:?} in the resolution line {line:?} (at most {MAX_SIDE})")
            })
    };
    match parts.as_slice() {
        ["-Y", h, "+X", w] => Ok((number(w)?, number(h)?)),
        [a, _, b, _]
            if ["-Y", "+Y", "-X", "+X"].contains(a) && ["-Y", "+Y", "-X", "+X"].contains(b) =>
        {
            Err(format!(
                "unsupported orientation {line:?} (only -Y height +X width is read)"
            ))
        }
        _ => Err(format!(
            "bad resolution line {line:?} (expected -Y height +X width)"
        )),
    }
}

/// Radiance's decoding of one pixel.
fn rgbe_to_rgb([r, g, b, e]: [u8; 4]) -> Vec3 {
    if e == 0 {
        return Vec3::ZERO;
    }
    let f = 2f32.powi(e as i32 - 136);
    Vec3::new(r as f32 + 0.5, g as f32 + 0.5, b as f32 + 0.5) * f
}

/// A cursor over the pixel data.
struct Reader<'a> {
    data: &'a [u8],
    at: usize,
}

impl Reader<'_> {
    fn take(&mut self, n: usize) -> Result<&[u8], String> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.data.len());
        let Some(end) = end else {
            return Err("truncated pixel data".into());
        };
        let s = &self.data[self.at..end];
        self.at = end;
        Ok(s)
    }

    /// One scanline into `out` (its length is the width).
    fn scanline(&mut self, out: &mut [[u8; 4]]) -> Result<(), String> {
        let w = out.len();
        let h = self.take(4)?;
        let head = [h[0], h[1], h[2], h[3]];
        if (8..=0x7fff).contains(&w) && head[0] == 2 && head[1] == 2 && head[2] & 0x80 == 0 {
            let n = ((head[2] as usize) << 8) | head[3] as usize;
            if n != w {
                return Err(format!(
                    "run-length scanline of {n} pixels, the width is {w}"
                ));
            }
            for c in 0..4 {
                let mut x = 0usize;
                while x < w {
                    let count = self.take(1)?[0] as usize;
                    if count > 128 {
                        let run = count - 128;
                        if x + run > w {
                            return Err("a run overruns the scanline".into());
                        }
                        let value = self.take(1)?[0];
                        for p in &mut out[x..x + run] {
                            p[c] = value;
                        }
                        x += run;
                    } else {
                        if count == 0 || x + count > w {
                            return Err("a literal span is empty or overruns the scanline".into());
                        }
                        let values = self.take(count)?;
                        for (p, &v) in out[x..x + count].iter_mut().zip(values) {
                            p[c] = v;
                        }
                        x += count;
                    }
                }
            }
            return Ok(());
        }
        // A flat scanline; its first pixel is the 4 bytes already read.
        out[0] = head;
        let rest = self.take(4 * (w - 1))?;
        for (p, px) in out[1..].iter_mut().zip(rest.chunks_exact(4)) {
            *p = [px[0], px[1], px[2], px[3]];
        }
        if out.iter().any(|p| p[0] == 1 && p[1] == 1 && p[2] == 1) {
            return Err("old-style run-length encoding (1 1 1 n pixels) is not supported".into());
        }
        Ok(())
    }
}
