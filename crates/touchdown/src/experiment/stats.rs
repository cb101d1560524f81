//! Descriptive statistics for the experiment reports: mean, median, variance, RMSE, Gaussian fit
//! and a Gaussian kernel density estimate (Fig. 13's "KDE vs Gaussian").

use touchdown_landing::stats as base;

/// Arithmetic mean; NaN for an empty slice (the landing crate's mean, NaN instead of `None` so
/// that an empty group prints as "–" in a table).
pub fn mean(xs: &[f64]) -> f64 {
    base::mean(xs).unwrap_or(f64::NAN)
}

/// Median (mean of the two middle values for an even count); NaN for an empty slice.
pub fn median(xs: &[f64]) -> f64 {
    base::median(xs).unwrap_or(f64::NAN)
}

/// Population variance (divides by n, as numpy's default `var` the paper's Python used); NaN
/// for an empty slice.
pub fn variance(xs: &[f64]) -> f64 {
    base::variance(xs).unwrap_or(f64::NAN)
}

/// Standard deviation (population).
pub fn std_dev(xs: &[f64]) -> f64 {
    variance(xs).sqrt()
}

/// Root mean square of the values (Eq. 28 applied to errors); NaN for an empty slice.
pub fn rms(xs: &[f64]) -> f64 {
    if xs.is_empty() {
        return f64::NAN;
    }
    (xs.iter().map(|x| x * x).sum::<f64>() / xs.len() as f64).sqrt()
}

/// The `q`-quantile (0 ≤ q ≤ 1) with linear interpolation between order statistics.
pub fn quantile(xs: &[f64], q: f64) -> f64 {
    if xs.is_empty() {
        return f64::NAN;
    }
    let mut v = xs.to_vec();
    v.sort_by(f64::total_cmp);
    let pos = q.clamp(0.0, 1.0) * (v.len() - 1) as f64;
    let lo = pos.floor() as usize;
    let hi = pos.ceil() as usize;
    match (v.get(lo), v.get(hi)) {
        (Some(a), Some(b)) => a + (b - a) * (pos - lo as f64),
        _ => f64::NAN,
    }
}

/// Gaussian density N(μ, σ, x) (Eq. 27).
pub fn gaussian_pdf(mu: f64, sigma: f64, x: f64) -> f64 {
    let z = (x - mu) / sigma;
    (-0.5 * z * z).exp() / (sigma * (std::f64::consts::TAU).sqrt())
}

/// Gaussian kernel density estimate at `x` with Silverman's rule-of-thumb bandwidth
/// h = 0.9 · min(σ, IQR/1.34) · n^(−1/5).
pub struct Kde {
    samples: Vec<f64>,
    bandwidth: f64,
}

impl Kde {
    /// A KDE of the samples; `None` when there are fewer than two distinct values.
    pub fn new(samples: &[f64]) -> Option<Self> {
        if samples.len() < 2 {
            return None;
        }
        let s = std_dev(samples);
        let iqr = quantile(samples, 0.75) - quantile(samples, 0.25);
        let spread = if iqr > 0.0 { s.min(iqr / 1.34) } else { s };
        let bandwidth = 0.9 * spread * (samples.len() as f64).powf(-0.2);
        // NaN fails too (a NaN spread: non-finite samples)
        if bandwidth.is_nan() || bandwidth <= 0.0 {
            return None;
        }
        Some(Self { samples: samples.to_vec(), bandwidth })
    }
    /// The bandwidth h.
    pub fn bandwidth(&self) -> f64 {
        self.bandwidth
    }
    /// Density at `x`.
    pub fn density(&self, x: f64) -> f64 {
        let h = self.bandwidth;
        self.samples.iter().map(|s| gaussian_pdf(*s, h, x)).sum::<f64>() / self.samples.len() as f64
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn basic_statistics() {
        let xs = [1.0, 2.0, 3.0, 4.0];
        assert_eq!(mean(&xs), 2.5);
        assert_eq!(median(&xs), 2.5);
        assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
        assert!((variance(&xs) - 1.25).abs() < 1e-15);
        assert!((rms(&[3.0, 4.0]) - (12.5f64).sqrt()).abs() < 1e-15);
        assert_eq!(quantile(&xs, 0.5), 2.5);
        assert!(mean(&[]).is_nan());
    }

    #[test]
    fn kde_integrates_to_one_and_tracks_the_gaussian() {
        let mut rng = touchdown_core::rng::Rng::new(3);
        let xs: Vec<f64> = (0..4000).map(|_| rng.gaussian(1.0, 0.5)).collect();
        let kde = Kde::new(&xs).unwrap();
        let dx = 0.01;
        let integral: f64 = (-300..500).map(|i| kde.density(i as f64 * dx) * dx).sum();
        // Riemann sum over ±4σ of a smooth density: the mass outside is < 1e-4
        assert!((integral - 1.0).abs() < 2e-3, "integral {integral}");
        // at the mode the KDE is within 5 % of the true density (bias h²/2·f'' plus noise for n = 4000)
        let f = gaussian_pdf(1.0, 0.5, 1.0);
        assert!((kde.density(1.0) - f).abs() / f < 0.05);
    }
}
