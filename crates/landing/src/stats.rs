//! Small statistics shared by the filters and the correction fit: median, and the circular mean
//! and median of angles.

use touchdown_core::euler::wrap_pi;

/// Arithmetic mean; `None` for an empty slice.
pub fn mean(values: &[f64]) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    Some(values.iter().sum::<f64>() / values.len() as f64)
}

/// Population variance (divides by n, as `numpy.var` and the paper's Table 3); `None` when empty.
pub fn variance(values: &[f64]) -> Option<f64> {
    let m = mean(values)?;
    Some(values.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / values.len() as f64)
}

/// Median (mean of the two middle values for an even count, as `numpy.median`); `None` when
/// empty. Sorts a copy with `total_cmp`, so the result never depends on input order.
pub fn median(values: &[f64]) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    let hi = v.get(n / 2).copied()?;
    if n % 2 == 1 {
        Some(hi)
    } else {
        let lo = v.get(n / 2 - 1).copied()?;
        Some(0.5 * (lo + hi))
    }
}

/// Circular mean of angles (rad): `atan2(Σ sin, Σ cos)`, in (−π, π]. `None` when empty or when the
/// resultant vanishes (angles spread evenly round the circle: no mean direction exists).
pub fn circular_mean(angles_rad: &[f64]) -> Option<f64> {
    if angles_rad.is_empty() {
        return None;
    }
    let (s, c) = angles_rad.iter().fold((0.0, 0.0), |(s, c), a| (s + a.sin(), c + a.cos()));
    // a resultant shorter than 1e-12 of the sample count has no meaningful direction
    if s.hypot(c) < 1e-12 * angles_rad.len() as f64 {
        return None;
    }
    Some(wrap_pi(s.atan2(c)))
}

/// Circular median of angles (rad): the sample angle that minimises the sum of arc distances
/// `Σ |wrap(aᵢ − m)|` (Fisher, *Statistical Analysis of Circular Data*, 1993, §2.3.2), in (−π, π].
/// Ties go to the first such sample in input order. `None` when empty.
///
/// Restricting the candidates to the samples is exact for an odd count; for an even count the arc
/// between the two middle samples is a plateau of minimisers and we return one of its ends,
/// whereas the linear median would return its midpoint.
pub fn circular_median(angles_rad: &[f64]) -> Option<f64> {
    let mut best: Option<(f64, f64)> = None;
    for &c in angles_rad {
        let cost: f64 = angles_rad.iter().map(|a| wrap_pi(a - c).abs()).sum();
        match best {
            Some((_, b)) if cost >= b => {}
            _ => best = Some((c, cost)),
        }
    }
    best.map(|(c, _)| wrap_pi(c))
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn median_odd_even_and_order() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(median(&[4.0, 1.0, 3.0, 2.0]), Some(2.5));
        assert_eq!(median(&[]), None);
    }

    #[test]
    fn circular_statistics_across_the_wrap() {
        let d = PI / 180.0;
        // 170°, 180°, -170°: linear mean would be 60°, the true mean direction is 180°
        let a = [170.0 * d, 180.0 * d, -170.0 * d];
        let m = circular_mean(&a).unwrap();
        assert!((wrap_pi(m - PI)).abs() < 1e-12, "mean {m}");
        let md = circular_median(&a).unwrap();
        assert!((wrap_pi(md - PI)).abs() < 1e-12, "median {md}");
        // an outlier pulls the mean, not the median
        let b = [178.0 * d, 179.0 * d, -179.0 * d, -178.0 * d, 90.0 * d];
        let md = circular_median(&b).unwrap();
        assert!((md - 179.0 * d).abs() < 1e-12 || (md + 179.0 * d).abs() < 1e-12, "median {}", md / d);
        let m = circular_mean(&b).unwrap();
        assert!(wrap_pi(m - PI).abs() > 5.0 * d, "mean is pulled by the outlier");
        assert_eq!(circular_mean(&[0.0, PI]), None, "opposite angles have no mean");
    }
}
