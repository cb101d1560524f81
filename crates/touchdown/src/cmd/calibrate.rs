//! `touchdown calibrate`: camera intrinsics and distortion from chessboard images (Zhang +
//! Levenberg–Marquardt, as OpenCV's `calibrateCamera`), written as an OpenCV FileStorage YAML camera
//! file (and optionally a ROS camera_info file).

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use nalgebra::Vector3;
use serde::Serialize;
use touchdown_vision::calibrate::{Calibration, CalibrationOptions, calibrate, chessboard_object_points};
use touchdown_vision::chessboard::find_chessboard;
use touchdown_vision::rodrigues::matrix_from_rvec;

use crate::camera_file::{CameraFileFormat, save_camera};
use crate::draw::{Canvas, GREEN, MAGENTA, RED, YELLOW};

const EXAMPLES: &str = "\
Examples:
  touchdown calibrate --cols 9 --rows 6 --square 0.025 left*.jpg -o cam.yaml
  touchdown calibrate --cols 8 --rows 5 --square 0.2 --fix-k3 --ros --annotate annotated/ shots/*.png -o cam.yaml

--cols/--rows count the INNER corners (OpenCV's patternSize): a board of 10×7 squares is 9×6.
Images that cannot be read, or where the whole board is not found, are skipped with a warning
naming them; fewer than 3 usable views, mixed image sizes or views that do not determine the camera
(e.g. all boards parallel) are errors. The camera file is OpenCV FileStorage YAML (camera_matrix,
distortion_coefficients, image_width, image_height, avg_reprojection_error); --ros also writes ROS
camera_info YAML next to it (CAM.ros.yaml).
Views whose RMS reprojection error exceeds 3× the median are flagged in the summary (kept in the
solution: remove those images and rerun if they are bad shots). Nothing is written on error.";

/// Arguments of `touchdown calibrate`.
#[derive(clap::Args, Debug)]
#[command(after_help = EXAMPLES)]
pub struct Args {
    /// Inner corners per chessboard row (OpenCV's patternSize width).
    #[arg(long)]
    pub cols: usize,
    /// Rows of inner corners (OpenCV's patternSize height).
    #[arg(long)]
    pub rows: usize,
    /// Side of a square in metres (scales the views' translations; the intrinsics do not depend on it).
    #[arg(long)]
    pub square: f64,
    /// Output camera file (OpenCV FileStorage YAML).
    #[arg(short, long, value_name = "CAM.yaml")]
    pub output: PathBuf,
    /// Also write ROS camera_info YAML, to the output path with the extension `.ros.yaml`.
    #[arg(long)]
    pub ros: bool,
    /// Write an annotated PNG per used image into this directory: detected corners (green, the
    /// first one yellow), reprojections (magenta), view RMS.
    #[arg(long, value_name = "DIR")]
    pub annotate: Option<PathBuf>,
    /// Keep k3 = 0 (OpenCV's CALIB_FIX_K3).
    #[arg(long)]
    pub fix_k3: bool,
    /// Keep p1 = p2 = 0 (OpenCV's CALIB_ZERO_TANGENT_DIST).
    #[arg(long)]
    pub zero_tangent: bool,
    /// Keep the principal point at the image centre (OpenCV's CALIB_FIX_PRINCIPAL_POINT).
    #[arg(long)]
    pub fix_principal_point: bool,
    /// Keep fx = fy (OpenCV's CALIB_FIX_ASPECT_RATIO with a ratio of 1).
    #[arg(long)]
    pub fix_aspect_ratio: bool,
    /// Print the summary as one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Chessboard images (PNG or JPEG), all of the same size.
    #[arg(required = true)]
    pub images: Vec<PathBuf>,
}

/// A view used in the calibration.
struct UsedView {
    path: PathBuf,
    corners: Vec<[f64; 2]>,
}

/// Machine-readable summary (`--json`).
#[derive(Serialize)]
struct Summary<'a> {
    output: &'a Path,
    width: u32,
    height: u32,
    fx: f64,
    fy: f64,
    cx: f64,
    cy: f64,
    dist: [f64; 5],
    /// σ of fx, fy, cx, cy, k1, k2, p1, p2, k3.
    std: [f64; 9],
    rms_px: f64,
    views: Vec<ViewSummary>,
    skipped: Vec<String>,
    iterations: usize,
    detection_ms: f64,
    calibration_ms: f64,
}

#[derive(Serialize)]
struct ViewSummary {
    image: String,
    rms_px: f64,
    outlier: bool,
}

/// Runs `touchdown calibrate`.
pub fn run(args: Args) -> Result<ExitCode> {
    if args.cols < 2 || args.rows < 2 {
        bail!("--cols and --rows count inner corners and must be at least 2 (got {}×{})", args.cols, args.rows);
    }
    if !(args.square.is_finite() && args.square > 0.0) {
        bail!("--square must be a positive length in metres (got {})", args.square);
    }
    let bar = indicatif::ProgressBar::new(args.images.len() as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:30} {pos}/{len} images {msg}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let mut size: Option<(usize, usize, PathBuf)> = None;
    let mut used: Vec<UsedView> = Vec::new();
    let mut skipped: Vec<String> = Vec::new();
    let mut detection_s = 0.0;
    for path in &args.images {
        bar.set_message(path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default());
        let img = match crate::io::load_gray(path) {
            Ok(i) => i,
            Err(e) => {
                bar.suspend(|| eprintln!("warning: {}: {e:#}; skipped", path.display()));
                skipped.push(path.display().to_string());
                bar.inc(1);
                continue;
            }
        };
        match &size {
            None => size = Some((img.width(), img.height(), path.clone())),
            Some((w, h, first)) if (*w, *h) != (img.width(), img.height()) => {
                bar.finish_and_clear();
                bail!(
                    "mixed image sizes: {} is {}×{} but {} is {w}×{h}; calibrate one camera resolution at a time",
                    path.display(),
                    img.width(),
                    img.height(),
                    first.display()
                );
            }
            Some(_) => {}
        }
        let t0 = Instant::now();
        let found = find_chessboard(&img, args.cols, args.rows)
            .with_context(|| format!("chessboard detection in {}", path.display()))?;
        detection_s += t0.elapsed().as_secs_f64();
        match found {
            Some(corners) => used.push(UsedView { path: path.clone(), corners }),
            None => {
                bar.suspend(|| {
                    eprintln!(
                        "warning: {}: no complete {}×{} chessboard found; skipped",
                        path.display(),
                        args.cols,
                        args.rows
                    )
                });
                skipped.push(path.display().to_string());
            }
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    let Some((w, h, _)) = size else { bail!("none of the {} images could be read", args.images.len()) };
    if used.len() < 3 {
        bail!(
            "only {} of {} images show the complete {}×{} chessboard; calibration needs at least 3 views \
             (check --cols/--rows: they count inner corners)",
            used.len(),
            args.images.len(),
            args.cols,
            args.rows
        );
    }
    let (w, h) = (u32::try_from(w)?, u32::try_from(h)?);
    let obj = chessboard_object_points(args.cols, args.rows, args.square);
    let views: Vec<Vec<[f64; 2]>> = used.iter().map(|u| u.corners.clone()).collect();
    let opts = CalibrationOptions {
        fix_k3: args.fix_k3,
        zero_tangent_dist: args.zero_tangent,
        fix_principal_point: args.fix_principal_point,
        fix_aspect_ratio: args.fix_aspect_ratio.then_some(1.0),
        ..CalibrationOptions::default()
    };
    let t0 = Instant::now();
    let cal = calibrate(&views, &obj, (w, h), &opts).context("calibration failed")?;
    let calibration_s = t0.elapsed().as_secs_f64();

    // everything is computed: now write (each file atomically)
    save_camera(&args.output, &cal.camera, CameraFileFormat::OpenCv, Some(cal.rms_px))?;
    let ros_path = args.output.with_extension("ros.yaml");
    if args.ros {
        save_camera(&ros_path, &cal.camera, CameraFileFormat::Ros, None)?;
    }
    if let Some(dir) = &args.annotate {
        for (k, u) in used.iter().enumerate() {
            annotate(dir, u, &cal, k, &obj).with_context(|| format!("annotating {}", u.path.display()))?;
        }
    }
    if args.json {
        let c = &cal.camera;
        let s = Summary {
            output: &args.output,
            width: w,
            height: h,
            fx: c.fx,
            fy: c.fy,
            cx: c.cx,
            cy: c.cy,
            dist: c.dist,
            std: cal.std_intrinsics,
            rms_px: cal.rms_px,
            views: used
                .iter()
                .zip(&cal.views)
                .map(|(u, v)| ViewSummary { image: u.path.display().to_string(), rms_px: v.rms_px, outlier: v.outlier })
                .collect(),
            skipped,
            iterations: cal.iterations,
            detection_ms: detection_s * 1e3,
            calibration_ms: calibration_s * 1e3,
        };
        println!("{}", serde_json::to_string(&s)?);
    } else {
        print_table(&args, &used, &cal, &skipped, w, h, detection_s, calibration_s);
        println!("wrote {}", args.output.display());
        if args.ros {
            println!("wrote {}", ros_path.display());
        }
    }
    Ok(ExitCode::SUCCESS)
}

#[allow(clippy::too_many_arguments)]
fn print_table(
    args: &Args,
    used: &[UsedView],
    cal: &Calibration,
    skipped: &[String],
    w: u32,
    h: u32,
    detection_s: f64,
    calibration_s: f64,
) {
    let c = &cal.camera;
    println!(
        "{} views of a {}×{} chessboard ({} skipped), {w}×{h} px, {} LM iterations",
        used.len(),
        args.cols,
        args.rows,
        skipped.len(),
        cal.iterations
    );
    println!("parameter        value          σ");
    let vals = [c.fx, c.fy, c.cx, c.cy, c.dist[0], c.dist[1], c.dist[2], c.dist[3], c.dist[4]];
    let names = ["fx [px]", "fy [px]", "cx [px]", "cy [px]", "k1", "k2", "p1", "p2", "k3"];
    for ((n, v), s) in names.iter().zip(vals).zip(cal.std_intrinsics) {
        let sigma = if s == 0.0 { "fixed".to_string() } else { format!("± {s:.3e}") };
        println!("{n:<10} {v:>14.6}   {sigma}");
    }
    println!("RMS reprojection error: {:.4} px", cal.rms_px);
    println!("view RMS [px]  image");
    for (u, v) in used.iter().zip(&cal.views) {
        let flag = if v.outlier { "  <- outlier (> 3× median)" } else { "" };
        println!("{:>12.4}  {}{flag}", v.rms_px, u.path.display());
    }
    let outliers = cal.outlier_views();
    if !outliers.is_empty() {
        println!("{} view(s) flagged as outliers; consider removing them and recalibrating", outliers.len());
    }
    println!(
        "time: detection {:.1} ms ({:.2} ms/image), calibration {:.1} ms",
        detection_s * 1e3,
        detection_s * 1e3 / (used.len() + skipped.len()).max(1) as f64,
        calibration_s * 1e3
    );
}

fn annotate(dir: &Path, u: &UsedView, cal: &Calibration, k: usize, obj: &[[f64; 3]]) -> Result<()> {
    let img = crate::io::load_gray(&u.path)?;
    let mut canvas = Canvas::from_gray(&img);
    let v = &cal.views[k];
    let rot = matrix_from_rvec(&Vector3::new(v.rvec[0], v.rvec[1], v.rvec[2]));
    let t = Vector3::new(v.tvec[0], v.tvec[1], v.tvec[2]);
    for w in u.corners.windows(2) {
        canvas.line(w[0], w[1], GREEN, 1);
    }
    for (i, (p, o)) in u.corners.iter().zip(obj).enumerate() {
        canvas.cross(*p, 4.0, if i == 0 { YELLOW } else { GREEN });
        let pc = rot * Vector3::new(o[0], o[1], o[2]) + t;
        if let Some(q) = cal.camera.project(&[pc.x, pc.y, pc.z]) {
            canvas.cross(q, 2.0, MAGENTA);
        }
    }
    let colour = if v.outlier { RED } else { GREEN };
    canvas.text([4.0, 4.0], &format!("{:.3}", v.rms_px), colour, 2);
    let stem = u.path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| format!("view{k}"));
    crate::io::write_atomic(&dir.join(format!("{stem}_calib.png")), &canvas.encode_png()?)
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    fn data() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../vision/tests/data/chessboard")
    }

    fn tmp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("touchdown-calibrate-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn args(images: Vec<PathBuf>, output: PathBuf) -> Args {
        Args {
            cols: 9,
            rows: 6,
            square: 0.025,
            output,
            ros: true,
            annotate: None,
            fix_k3: false,
            zero_tangent: false,
            fix_principal_point: false,
            fix_aspect_ratio: false,
            json: true,
            images,
        }
    }

    fn left_images() -> Vec<PathBuf> {
        let mut v: Vec<PathBuf> =
            std::fs::read_dir(data().join("real/left")).unwrap().map(|e| e.unwrap().path()).collect();
        v.sort();
        v
    }

    fn peers_python() -> Option<PathBuf> {
        let p = std::env::var_os("TOUCHDOWN_PEERS_PYTHON")
            .map(PathBuf::from)
            .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../.peers-venv/bin/python"));
        p.exists().then_some(p)
    }

    /// The real left photos (plus a board-free image, skipped): the written camera file loads back,
    /// matches OpenCV's calibration of the same photos by the figures (fx, fy 0.5 %,
    /// cx, cy 1 px, RMS 5 %), and cv2.FileStorage reads the same numbers to 1e-15 relative (the
    /// file holds them in shortest round-trip form; OpenCV's own number parser can land 1 ulp away).
    #[test]
    fn real_photos_give_a_camera_file_opencv_loads() {
        let dir = tmp("real");
        let out = dir.join("cam.yaml");
        let blank = dir.join("blank.png");
        crate::io::save_png(&blank, &touchdown_core::image::GrayImage::new(640, 480, 128)).unwrap();
        let mut imgs = left_images();
        imgs.push(blank);
        let mut a = args(imgs, out.clone());
        a.annotate = Some(dir.join("ann"));
        assert_eq!(run(a).unwrap(), ExitCode::SUCCESS);
        let file = crate::camera_file::load_camera_file(&out).unwrap();
        let cam = file.camera;
        let fx: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(data().join("opencv_real.json")).unwrap()).unwrap();
        let cv = &fx["calibration"]["left"];
        let g = |k: &str| cv[k].as_f64().unwrap();
        assert!((cam.fx / g("fx") - 1.0).abs() < 0.005 && (cam.fy / g("fy") - 1.0).abs() < 0.005);
        assert!((cam.cx - g("cx")).abs() < 1.0 && (cam.cy - g("cy")).abs() < 1.0);
        let rms = file.avg_reprojection_error_px.expect("avg_reprojection_error written");
        assert!((rms / g("rms") - 1.0).abs() < 0.05);
        assert!(dir.join("cam.ros.yaml").exists());
        assert_eq!(std::fs::read_dir(dir.join("ann")).unwrap().count(), 13, "one annotated image per used view");
        let Some(py) = peers_python() else {
            eprintln!("SKIPPED: peers venv not found at .peers-venv, run bash ../shared/peers/setup.sh .peers-venv");
            return;
        };
        let script = "import sys, cv2, json\n\
            fs = cv2.FileStorage(sys.argv[1], cv2.FILE_STORAGE_READ)\n\
            K = fs.getNode('camera_matrix').mat(); d = fs.getNode('distortion_coefficients').mat()\n\
            print(json.dumps({'K': K.ravel().tolist(), 'd': d.ravel().tolist(), \
            'w': fs.getNode('image_width').real(), 'e': fs.getNode('avg_reprojection_error').real()}))\n";
        let res = std::process::Command::new(py).arg("-c").arg(script).arg(&out).output().unwrap();
        assert!(res.status.success(), "python: {}", String::from_utf8_lossy(&res.stderr));
        let v: serde_json::Value = serde_json::from_slice(&res.stdout).unwrap();
        let k: Vec<f64> = v["K"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
        let close =
            |a: &[f64], b: &[f64]| a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() <= 1e-15 * y.abs());
        assert!(close(&k, &[cam.fx, 0.0, cam.cx, 0.0, cam.fy, cam.cy, 0.0, 0.0, 1.0]), "{k:?} vs {cam:?}");
        let d: Vec<f64> = v["d"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
        assert!(close(&d, &cam.dist), "{d:?} vs {:?}", cam.dist);
        assert_eq!(v["w"].as_f64(), Some(640.0));
        assert!(close(&[v["e"].as_f64().unwrap()], &[rms]));
    }

    /// Fewer than 3 usable views, mixed image sizes: a clear error, and an existing output file is
    /// left as it was.
    #[test]
    fn bad_sets_are_errors_and_write_nothing() {
        let dir = tmp("bad");
        let out = dir.join("cam.yaml");
        std::fs::write(&out, "previous content").unwrap();
        let imgs = left_images();
        let e = run(args(imgs[..2].to_vec(), out.clone())).unwrap_err();
        assert!(format!("{e:#}").contains("at least 3 views"), "{e:#}");
        let mut mixed = imgs.clone();
        mixed.push(data().join("real/udacity/calibration2.jpg"));
        let e = run(args(mixed, out.clone())).unwrap_err();
        assert!(format!("{e:#}").contains("mixed image sizes"), "{e:#}");
        let mut wrong = args(imgs, out.clone());
        wrong.cols = 8;
        wrong.rows = 5;
        let e = run(wrong).unwrap_err();
        assert!(format!("{e:#}").contains("inner corners"), "{e:#}");
        assert_eq!(std::fs::read_to_string(&out).unwrap(), "previous content");
        assert!(!dir.join("cam.ros.yaml").exists());
    }
}
