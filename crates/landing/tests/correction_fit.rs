//! The correction fit (Sec. 4.2) against synthetic static-hover data generated from the error model:
//! exact recovery without noise, recovery within derived statistical bounds with noise.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use nalgebra::Vector3;
use touchdown_core::rng::Rng;
use touchdown_landing::correction::{BiasStatistic, CorrectionModel, FitOptions, FitSample, fit};

/// The paper's 17 hover stations at 10 m: the centre, and NE/SE/SW/NW at {2,3,4,5}·√2 m.
fn stations() -> Vec<Vector3<f64>> {
    let mut v = vec![Vector3::new(0.0, 0.0, -10.0)];
    for (sn, se) in [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)] {
        for d in [2.0, 3.0, 4.0, 5.0] {
            v.push(Vector3::new(sn * d, se * d, -10.0));
        }
    }
    v
}

fn truth_model() -> CorrectionModel {
    CorrectionModel { alpha_r: 0.025, beta_r: 0.028, beta_theta_rad: (-4.0f64).to_radians(), beta_d_m: 0.49 }
}

/// One sample per station, the estimate being the error model applied to the truth.
fn noise_free_samples(m: &CorrectionModel) -> Vec<FitSample> {
    stations()
        .into_iter()
        .map(|gt| FitSample { estimated_pad_to_uav_ned_m: m.distort(&gt), true_pad_to_uav_ned_m: gt })
        .collect()
}

#[test]
fn fit_then_apply_removes_a_noise_free_bias_exactly() {
    let m = truth_model();
    let samples = noise_free_samples(&m);
    let f = fit(&samples, &FitOptions::default()).unwrap();
    for stat in [BiasStatistic::Mean, BiasStatistic::Median] {
        let fitted = f.model(stat);
        assert!((fitted.alpha_r - m.alpha_r).abs() < 1e-12, "{fitted:?}");
        assert!((fitted.beta_r - m.beta_r).abs() < 1e-12);
        assert!((fitted.beta_theta_rad - m.beta_theta_rad).abs() < 1e-12);
        assert!((fitted.beta_d_m - m.beta_d_m).abs() < 1e-12);
        for s in &samples {
            let corrected = fitted.apply(&s.estimated_pad_to_uav_ned_m);
            let err = (corrected - s.true_pad_to_uav_ned_m).norm();
            assert!(err < 1e-9, "residual {err} m at {:?}", s.true_pad_to_uav_ned_m);
        }
    }
    assert!((f.r2_radial - 1.0).abs() < 1e-12, "a noise-free line explains all variance");
}

#[test]
fn noisy_fit_recovers_the_parameters_within_derived_bounds() {
    let m = truth_model();
    let (sigma_r, sigma_theta, sigma_d) = (0.05, 0.5f64.to_radians(), 0.12);
    let per_station = 400;
    let mut rng = Rng::derive(2022, 3625);
    let mut samples = Vec::new();
    let mut true_r = Vec::new();
    // The 16 off-centre stations: at the centre, additive radial noise would make r0 negative
    // (r + β_r + ε < 0) and the measured |r0| folds, which is not this error model.
    for gt in stations().into_iter().skip(1) {
        let r = gt.x.hypot(gt.y);
        let theta = gt.x.atan2(gt.y);
        for _ in 0..per_station {
            // the error model with additive noise in each cylindrical component:
            // r0 (1 − α) = r + β_r + ε,  θ0 = θ + β_θ + η,  D0 = D + β_D + ζ
            let r0 = (r + m.beta_r + rng.gaussian(0.0, sigma_r)) / (1.0 - m.alpha_r);
            let th0 = theta + m.beta_theta_rad + rng.gaussian(0.0, sigma_theta);
            let d0 = gt.z + m.beta_d_m + rng.gaussian(0.0, sigma_d);
            let est = Vector3::new(r0 * th0.sin(), r0 * th0.cos(), d0);
            samples.push(FitSample { estimated_pad_to_uav_ned_m: est, true_pad_to_uav_ned_m: gt });
            true_r.push(r);
        }
    }
    let n = samples.len() as f64;
    let f = fit(&samples, &FitOptions::default()).unwrap();

    // Radial line. The regressor r0 carries the noise ε, so OLS of e_r = α r0 + β + ε on r0
    // converges to α* = α + σ²(1 − α)/(Var r + σ²) (regression dilution; this α* is the best
    // linear predictor of the error given r0, i.e. what the correction should subtract), and
    // β* = E[e_r] − α* E[r0].
    let mean_r = true_r.iter().sum::<f64>() / n;
    let var_r = true_r.iter().map(|r| (r - mean_r).powi(2)).sum::<f64>() / n;
    let a = m.alpha_r;
    let alpha_star = a + sigma_r * sigma_r * (1.0 - a) / (var_r + sigma_r * sigma_r);
    let mean_r0 = (mean_r + m.beta_r) / (1.0 - a);
    let beta_star = (a * mean_r0 + m.beta_r) - alpha_star * mean_r0;
    // standard error of an OLS slope: σ_resid / (√n · sd(r0)), σ_resid ≈ σ_r; intercept SE ≈ the
    // slope SE times the rms of r0. 5 standard errors: a false failure about once in 2 million runs.
    let sd_r0 = (var_r + sigma_r * sigma_r).sqrt() / (1.0 - a);
    let se_slope = sigma_r / (n.sqrt() * sd_r0);
    let se_icpt = se_slope * (sd_r0 * sd_r0 + mean_r0 * mean_r0).sqrt();
    assert!((f.alpha_r - alpha_star).abs() < 5.0 * se_slope, "α {} vs {} ± {}", f.alpha_r, alpha_star, se_slope);
    assert!((f.beta_r_m - beta_star).abs() < 5.0 * se_icpt, "β_r {} vs {} ± {}", f.beta_r_m, beta_star, se_icpt);
    // and the dilution is small here: α* − α ≈ 6e-4
    assert!((alpha_star - a).abs() < 1e-3);

    // Angular bias over the 16 off-centre stations: SE of a mean σ/√n, of a median √(π/2)·σ/√n.
    let n_ang = (16 * per_station) as f64;
    let se_mean = sigma_theta / n_ang.sqrt();
    let se_median = (std::f64::consts::PI / 2.0).sqrt() * se_mean;
    let ang = f.angular_error_rad;
    assert_eq!(ang.n, 16 * per_station);
    assert!((ang.mean - m.beta_theta_rad).abs() < 5.0 * se_mean, "β_θ mean {}", ang.mean.to_degrees());
    assert!((ang.median - m.beta_theta_rad).abs() < 5.0 * se_median, "β_θ median {}", ang.median.to_degrees());
    // variance of a Gaussian sample: SE σ²·√(2/n)
    let v_se = sigma_theta * sigma_theta * (2.0 / n_ang).sqrt();
    assert!((ang.variance - sigma_theta * sigma_theta).abs() < 5.0 * v_se, "Var θ {}", ang.variance);

    let se_d = sigma_d / n.sqrt();
    let d = f.vertical_error_m;
    assert!((d.mean - m.beta_d_m).abs() < 5.0 * se_d, "β_D mean {}", d.mean);
    assert!((d.median - m.beta_d_m).abs() < 5.0 * (std::f64::consts::PI / 2.0).sqrt() * se_d);
    assert!((d.variance - sigma_d * sigma_d).abs() < 5.0 * sigma_d * sigma_d * (2.0 / n).sqrt());

    // the angular error does not depend on distance in this model: its r² must be near 0 (the
    // paper's 0.35 threshold for discarding the dependence)
    assert!(f.r2_angular_vs_distance < 0.35, "{}", f.r2_angular_vs_distance);
    // r² (Eq. 23) of the radial line: explained α*² Var(r0) over Var(e_r), with
    // Var(e_r) = α² Var(r0) + σ² + 2α Cov(r0, ε) and Cov(r0, ε) = σ²/(1 − α). The sampling SE of r²
    // is about 2√r²(1 − r²)/√n ≈ 0.01 here; 0.05 is 5 of them.
    let var_r0 = sd_r0 * sd_r0;
    let var_e = a * a * var_r0 + sigma_r * sigma_r + 2.0 * a * sigma_r * sigma_r / (1.0 - a);
    let r2_pred = alpha_star * alpha_star * var_r0 / var_e;
    assert!((f.r2_radial - r2_pred).abs() < 0.05, "r² {} vs predicted {r2_pred}", f.r2_radial);

    // the fitted correction shrinks the horizontal error of the samples: the residual RMS falls from
    // the bias-dominated raw error to the noise floor
    let model = f.model(BiasStatistic::Median);
    let rms = |g: &dyn Fn(&FitSample) -> Vector3<f64>| -> f64 {
        (samples.iter().map(|s| (g(s) - s.true_pad_to_uav_ned_m).xy().norm_squared()).sum::<f64>() / n).sqrt()
    };
    let raw = rms(&|s| s.estimated_pad_to_uav_ned_m);
    let corrected = rms(&|s| model.apply(&s.estimated_pad_to_uav_ned_m));
    assert!(corrected < 0.5 * raw, "raw {raw} m, corrected {corrected} m");
}

#[test]
fn the_centre_station_is_left_out_of_the_angular_statistics() {
    let m = truth_model();
    let samples = noise_free_samples(&m);
    let f = fit(&samples, &FitOptions::default()).unwrap();
    assert_eq!(f.angular_error_rad.n, 16);
    assert_eq!(f.radial_error_m.n, 17);
}

#[test]
fn degenerate_data_are_errors_not_panics() {
    let one = FitSample {
        estimated_pad_to_uav_ned_m: Vector3::new(3.0, 3.0, -10.0),
        true_pad_to_uav_ned_m: Vector3::new(3.0, 3.0, -10.0),
    };
    assert!(fit(&[one, one], &FitOptions::default()).is_err(), "too few");
    assert!(fit(&[one, one, one, one], &FitOptions::default()).is_err(), "one distance only");
    let nan = FitSample { estimated_pad_to_uav_ned_m: Vector3::new(f64::NAN, 0.0, 0.0), ..one };
    assert!(fit(&[nan, nan, nan], &FitOptions::default()).is_err());
}

#[test]
fn fast_angular_median_equals_the_circular_median_search() {
    // concentrated errors around 179° (across the ±180° wrap), odd count: both pick one sample
    use touchdown_landing::stats::circular_median;
    let mut rng = Rng::derive(5, 6);
    let mut samples = Vec::new();
    let mut errors = Vec::new();
    for k in 0..201 {
        let gt = Vector3::new(3.0 + (k % 3) as f64, 2.0 - (k % 5) as f64, -10.0);
        let e_theta = (179.0f64).to_radians() + rng.gaussian(0.0, 0.05);
        let c = touchdown_core::geodesy::Cylindrical::from_ned(&gt);
        let est = touchdown_core::geodesy::Cylindrical { theta_rad: c.theta_rad + e_theta, ..c }.to_ned();
        samples.push(FitSample { estimated_pad_to_uav_ned_m: est, true_pad_to_uav_ned_m: gt });
        errors.push(touchdown_core::euler::wrap_pi(e_theta));
    }
    let f = fit(&samples, &FitOptions::default()).unwrap();
    let slow = circular_median(&errors).unwrap();
    // 1e-12 rad: the two differ only by the rounding of wrap(centre + (a − centre))
    assert!(touchdown_core::euler::wrap_pi(f.angular_error_rad.median - slow).abs() < 1e-12);
}
