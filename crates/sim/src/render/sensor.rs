//! The sensor: linear radiance → electrons → noise → gamma-encoded 8-bit pixels (model in the
//! [`crate::camera`] module docs).

use rayon::prelude::*;
use touchdown_core::image::{GrayImage, PixelRect};
use touchdown_core::rng::Rng;

use crate::camera::SimCameraConfig;

/// Entries of the gamma table, indexed by the normalised value quantised to 16 bits. The
/// quantisation moves a value by at most 1/131070 of full scale, which changes the 8-bit output by
/// at most ≈0.15 DN at the darkest levels (where `v^(1/γ)` is steepest) and never by a full step
/// except where the exact value sits within that distance of a rounding boundary.
const LUT_SIZE: usize = 65_536;

/// The photometric half of the camera: exposure, noise and gamma.
#[derive(Clone, Debug)]
pub struct Sensor {
    exposure: f32,
    full_well_e: f32,
    shot_noise: bool,
    read_noise_e: f32,
    lut: Vec<u8>,
}

/// Approximately standard normal from 64 random bits: the Irwin–Hall sum of four 16-bit uniforms,
/// centred and scaled to unit variance (exact mean and variance; tails end at ±√12 ≈ 3.46).
#[inline]
fn irwin_hall4(bits: u64) -> f32 {
    let u = |k: u32| ((bits >> (16 * k)) & 0xFFFF) as f32;
    // each (b + 0.5)/65536 is uniform on (0, 1): the sum of four has mean 2, variance 1/3
    let s = (u(0) + u(1) + u(2) + u(3) + 2.0) * (1.0 / 65_536.0);
    (s - 2.0) * 1.732_050_8
}

impl Sensor {
    /// The sensor of a (validated) camera configuration.
    pub fn new(c: &SimCameraConfig) -> Self {
        let inv_gamma = 1.0 / c.gamma;
        let lut = (0..LUT_SIZE)
            .map(|i| {
                let v = i as f64 / (LUT_SIZE - 1) as f64;
                (255.0 * v.powf(inv_gamma)).round().clamp(0.0, 255.0) as u8
            })
            .collect();
        Self {
            exposure: c.exposure_scale as f32,
            full_well_e: c.full_well_e as f32,
            shot_noise: c.shot_noise,
            read_noise_e: c.read_noise_e as f32,
            lut,
        }
    }

    /// True when the sensor adds noise.
    pub fn is_noisy(&self) -> bool {
        self.shot_noise || self.read_noise_e > 0.0
    }

    /// The 8-bit value of a normalised linear value `v` (1 = full well), without noise.
    #[inline]
    pub fn encode(&self, v: f32) -> u8 {
        let idx = (v.clamp(0.0, 1.0) * (LUT_SIZE - 1) as f32 + 0.5) as usize;
        self.lut.get(idx).copied().unwrap_or(255)
    }

    /// Exposes a radiance image (row-major, `width` wide) into `out`; `seed` drives the noise, one
    /// derived stream per row.
    pub fn expose(&self, radiance: &[f32], width: usize, seed: u64, out: &mut GrayImage) {
        self.expose_window(radiance, width, seed, None, out);
    }

    /// [`Sensor::expose`] restricted to `window` (clipped to the image; `None`: the whole image):
    /// pixels outside it are 0 and only the radiance inside it is read. Inside, every pixel is the
    /// one [`Sensor::expose`] gives: row `j`'s noise stream `Rng::derive(seed, j)` is advanced past
    /// the `x0` draws of the columns left of the window (one xoshiro step each, ≈ 1 ns) before
    /// the window's pixels draw theirs, left to right.
    pub fn expose_window(
        &self,
        radiance: &[f32],
        width: usize,
        seed: u64,
        window: Option<PixelRect>,
        out: &mut GrayImage,
    ) {
        let height = radiance.len().checked_div(width).unwrap_or(0);
        out.resize(width, height);
        let full = PixelRect::full(width, height);
        let win = window.map_or(full, |w| w.intersect(&full));
        let data = out.data_mut();
        if win.is_empty() {
            data.fill(0);
            return;
        }
        let (x0, x1) = (win.x0, win.x1());
        data[..win.y0 * width].fill(0);
        data[win.y1() * width..].fill(0);
        let rows = &mut data[win.y0 * width..win.y1() * width];
        let src_rows = &radiance[win.y0 * width..win.y1() * width];
        let noisy = self.is_noisy();
        rows.par_chunks_mut(width).zip(src_rows.par_chunks(width)).enumerate().for_each(|(r, (dst, src))| {
            dst[..x0].fill(0);
            dst[x1..].fill(0);
            let (dst, src) = (&mut dst[x0..x1], &src[x0..x1]);
            if !noisy {
                for (d, &l) in dst.iter_mut().zip(src) {
                    *d = self.encode(l * self.exposure);
                }
                return;
            }
            let mut rng = Rng::derive(seed, (win.y0 + r) as u64);
            // the draws of the pixels left of the window: the stream is consumed left to right
            for _ in 0..x0 {
                rng.next_u64();
            }
            let fw = self.full_well_e;
            let read2 = self.read_noise_e * self.read_noise_e;
            for (d, &l) in dst.iter_mut().zip(src) {
                let e = (l * self.exposure).clamp(0.0, 1.0) * fw;
                let var = if self.shot_noise { e + read2 } else { read2 };
                let z = irwin_hall4(rng.next_u64());
                *d = self.encode((e + var.sqrt() * z) / fw);
            }
        });
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn irwin_hall_has_unit_variance() {
        let mut r = Rng::new(3);
        let n = 200_000;
        let xs: Vec<f64> = (0..n).map(|_| irwin_hall4(r.next_u64()) as f64).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        // standard errors 1/√n ≈ 0.0022 (mean) and ≈ √(2/n) ≈ 0.003 (variance); 5σ
        assert!(mean.abs() < 0.012, "mean {mean}");
        assert!((var - 1.0).abs() < 0.016, "var {var}");
    }

    #[test]
    fn gamma_encoding_matches_the_formula() {
        let s = Sensor::new(&SimCameraConfig::default());
        for &v in &[0.0f32, 0.001, 0.04, 0.2, 0.5, 0.85, 1.0] {
            let exact = 255.0 * (v as f64).powf(1.0 / 1.5);
            assert!((s.encode(v) as f64 - exact).abs() <= 0.5 + 0.16, "{v}: {} vs {exact}", s.encode(v));
        }
    }
}
