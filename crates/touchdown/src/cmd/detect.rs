//! `touchdown detect`: ArUco markers (and their pose, given a camera and the marker size) in
//! image files, as text or as one JSON object per image (the contract in DESIGN.md).

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use serde::Serialize;
use touchdown_vision::camera::CameraModel;
use touchdown_vision::detect::{ArucoDetector, CornerRefinement, DetectedMarker, DetectorParams};
use touchdown_vision::dictionary::Dictionary;
use touchdown_vision::pose::solve_square;
use touchdown_vision::rodrigues::matrix_from_rvec;

use crate::draw::{Canvas, GREEN, MAGENTA, RED, YELLOW};

const EXAMPLES: &str = "\
Examples:
  touchdown detect frame.png
  touchdown detect --dict 6x6_250 --json shots/*.jpg > detections.jsonl
  touchdown detect --camera cam.yaml --marker-size 1.0 --json --annotate out/ frame.png

With --json, each image gives one line:
  {\"image\": PATH, \"width\": W, \"height\": H, \"markers\": [{\"id\": N, \"corners\": [[x,y]x4],
   \"rvec\": [3], \"tvec\": [3], \"reprojection_error_px\": F}], \"elapsed_ms\": F}
corners in OpenCV order (TL, TR, BR, BL) and pixel-centre convention; rvec/tvec (OpenCV's
convention, metres) only with --camera and --marker-size; elapsed_ms = detection + pose, without
file reading and decoding. Images that cannot be read are reported on stderr and make the exit
status non-zero; the other images are still processed.

Benchmarking: --repeat N detects N times per image (elapsed_ms: the fastest); --timing adds
  \"thread_cpu_ms\": [F x N]
to each JSON line: the thread CPU time of each of the N runs (what the detection costs on a
loaded machine, from /proc/thread-self/schedstat; Linux only), e.g.
  touchdown detect --json --repeat 5 --timing frames/*.png";

/// Corner refinement choice on the command line.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Refine {
    /// Sub-pixel corners: lines fitted to the sub-pixel edges of the marker border.
    Subpix,
    /// Integer corners of the contour polygon (OpenCV's default).
    None,
}

/// Arguments of `touchdown detect`.
#[derive(clap::Args, Debug)]
#[command(after_help = EXAMPLES)]
pub struct Args {
    /// Dictionary (OpenCV names: 5x5_1000, DICT_6X6_250, apriltag_36h11, ...).
    #[arg(long, default_value = "5x5_1000")]
    pub dict: String,
    /// Camera file (OpenCV or ROS YAML) for the marker pose; needs --marker-size.
    #[arg(long, requires = "marker_size")]
    pub camera: Option<PathBuf>,
    /// Marker side in metres (outer edge of the black border); needs --camera.
    #[arg(long, requires = "camera")]
    pub marker_size: Option<f64>,
    /// One JSON object per image and line instead of text.
    #[arg(long)]
    pub json: bool,
    /// Corner refinement.
    #[arg(long, value_enum, default_value = "subpix")]
    pub refine: Refine,
    /// Write an annotated PNG per image into this directory (corners, ids, pose axes).
    #[arg(long, value_name = "DIR")]
    pub annotate: Option<PathBuf>,
    /// Also draw the rejected candidates in the annotated images.
    #[arg(long)]
    pub show_rejected: bool,
    /// Detect N times per image (benchmarks: elapsed_ms is the fastest run, and the process's
    /// CPU time grows by N detections per image). Results are identical every time.
    #[arg(long, default_value_t = 1, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=1000))]
    pub repeat: u32,
    /// Also report each run's thread CPU time (`thread_cpu_ms`, one per --repeat) in the JSON
    /// and text output: the span of elapsed_ms, measured as CPU time of the calling thread in
    /// nanoseconds (Linux's /proc/thread-self/schedstat; an error elsewhere).
    #[arg(long)]
    pub timing: bool,
    /// Images to process (PNG or JPEG; any bit depth, converted to grey as OpenCV does).
    #[arg(required = true)]
    pub images: Vec<PathBuf>,
}

/// One marker in the JSON output.
#[derive(Serialize, Debug, Clone, PartialEq)]
pub struct MarkerJson {
    /// Marker id.
    pub id: u32,
    /// Corners TL, TR, BR, BL (px).
    pub corners: [[f64; 2]; 4],
    /// Rotation vector {c} ← {t} (OpenCV), with a camera.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rvec: Option<[f64; 3]>,
    /// Translation {c} ← {t} (m), with a camera.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tvec: Option<[f64; 3]>,
    /// RMS reprojection error of the pose (px), with a camera.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reprojection_error_px: Option<f64>,
}

/// One image in the JSON output.
#[derive(Serialize, Debug, Clone, PartialEq)]
pub struct ImageJson {
    /// The path as given.
    pub image: String,
    /// Width (px).
    pub width: usize,
    /// Height (px).
    pub height: usize,
    /// Markers found.
    pub markers: Vec<MarkerJson>,
    /// Detection + pose time (ms), decoding excluded.
    pub elapsed_ms: f64,
    /// With `--timing`: the thread CPU time (ms) of each detection + pose run, in run order.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub thread_cpu_ms: Option<Vec<f64>>,
}

/// CPU time of the calling thread, read from Linux's `/proc/thread-self/schedstat` (its first
/// field is the time the thread has run, in ns). The kernel brings that sum up to date when the
/// thread is descheduled, so each reading first yields the CPU (`sched_yield`): the value read
/// then covers everything the thread ran until the yield. Std-only: no `clock_gettime` binding is
/// needed. A reading costs the yield, a seek and one `read` (≈ 1–2 µs, of which the part between the two
/// readings' update points is charged to the interval, as Python's `time.thread_time_ns()` calls
/// are charged to OpenCV's in bench/aruco).
struct ThreadCpuClock {
    file: std::fs::File,
    thread: std::thread::ThreadId,
}

impl ThreadCpuClock {
    const PATH: &'static str = "/proc/thread-self/schedstat";

    /// Opens the calling thread's schedstat file (readings must come from this thread).
    fn open() -> Result<Self> {
        let file = std::fs::File::open(Self::PATH)
            .with_context(|| format!("--timing needs {} (Linux with schedstat)", Self::PATH))?;
        let clock = Self { file, thread: std::thread::current().id() };
        clock.now_ns()?;
        Ok(clock)
    }

    /// The thread's CPU time so far (ns).
    fn now_ns(&self) -> Result<u64> {
        use std::io::{Read, Seek, SeekFrom};
        if std::thread::current().id() != self.thread {
            bail!("the thread CPU clock was read from another thread");
        }
        std::thread::yield_now();
        let mut buf = [0u8; 96];
        // rewind and read (portable std; procfs regenerates the line on every read from offset 0)
        let mut file = &self.file;
        let n = file
            .seek(SeekFrom::Start(0))
            .and_then(|_| file.read(&mut buf))
            .with_context(|| format!("cannot read {}", Self::PATH))?;
        let text = std::str::from_utf8(&buf[..n]).unwrap_or("");
        text.split_ascii_whitespace()
            .next()
            .and_then(|f| f.parse().ok())
            .with_context(|| format!("{} does not start with a run time in ns: {text:?}", Self::PATH))
    }
}

/// The camera and marker side for `--camera`/`--marker-size`.
struct PoseSetup {
    camera: CameraModel,
    side_m: f64,
}

fn load_pose_setup(args: &Args) -> Result<Option<PoseSetup>> {
    match (&args.camera, args.marker_size) {
        (None, _) => Ok(None),
        (Some(path), Some(side)) => {
            if !(side.is_finite() && side > 0.0) {
                bail!("--marker-size must be a positive number of metres, got {side}");
            }
            let camera = crate::camera_file::load_camera(path)?;
            Ok(Some(PoseSetup { camera, side_m: side }))
        }
        (Some(_), None) => bail!("--camera needs --marker-size"),
    }
}

/// Detection + (optional) pose of one decoded image; returns the JSON record.
fn process(
    det: &mut ArucoDetector<'_>,
    pose: Option<&PoseSetup>,
    path: &Path,
    img: &touchdown_core::image::GrayImage,
    repeat: u32,
    clock: Option<&ThreadCpuClock>,
) -> Result<(ImageJson, Vec<DetectedMarker>)> {
    let mut best: Option<(ImageJson, Vec<DetectedMarker>)> = None;
    let mut cpu_ms = clock.map(|_| Vec::with_capacity(repeat as usize));
    for _ in 0..repeat.max(1) {
        let c0 = clock.map(ThreadCpuClock::now_ns).transpose()?;
        let run = process_once(det, pose, path, img)?;
        if let (Some(c), Some(c0), Some(v)) = (clock, c0, cpu_ms.as_mut()) {
            v.push(c.now_ns()?.saturating_sub(c0) as f64 / 1e6);
        }
        if best.as_ref().is_none_or(|b| run.0.elapsed_ms < b.0.elapsed_ms) {
            best = Some(run);
        }
    }
    let (mut rec, found) = best.context("no detection run")?;
    rec.thread_cpu_ms = cpu_ms;
    Ok((rec, found))
}

fn process_once(
    det: &mut ArucoDetector<'_>,
    pose: Option<&PoseSetup>,
    path: &Path,
    img: &touchdown_core::image::GrayImage,
) -> Result<(ImageJson, Vec<DetectedMarker>)> {
    if let Some(p) = pose
        && (p.camera.width as usize, p.camera.height as usize) != (img.width(), img.height())
    {
        bail!(
            "{} is {}×{} but the camera file describes {}×{} images",
            path.display(),
            img.width(),
            img.height(),
            p.camera.width,
            p.camera.height
        );
    }
    let t0 = Instant::now();
    let found = det.detect(img).with_context(|| format!("detection failed on {}", path.display()))?.to_vec();
    let mut markers = Vec::with_capacity(found.len());
    for m in &found {
        let mut rec =
            MarkerJson { id: m.id, corners: m.corners_px, rvec: None, tvec: None, reprojection_error_px: None };
        if let Some(p) = pose {
            // a marker whose pose cannot be solved (degenerate corners) is still reported, without pose
            if let Ok(sol) = solve_square(&m.corners_px, p.side_m, &p.camera) {
                let b = sol.best;
                rec.rvec = Some([b.rvec[0], b.rvec[1], b.rvec[2]]);
                rec.tvec = Some([b.tvec[0], b.tvec[1], b.tvec[2]]);
                rec.reprojection_error_px = Some(b.reprojection_error_px);
            }
        }
        markers.push(rec);
    }
    let elapsed_ms = t0.elapsed().as_secs_f64() * 1e3;
    Ok((
        ImageJson {
            image: path.display().to_string(),
            width: img.width(),
            height: img.height(),
            markers,
            elapsed_ms,
            thread_cpu_ms: None,
        },
        found,
    ))
}

fn annotate(
    dir: &Path,
    path: &Path,
    img: &touchdown_core::image::GrayImage,
    rec: &ImageJson,
    det: &ArucoDetector<'_>,
    pose: Option<&PoseSetup>,
) -> Result<PathBuf> {
    let mut c = Canvas::from_gray(img);
    let thick = if img.width().max(img.height()) > 1200 { 2 } else { 1 };
    for r in det.rejected() {
        c.polygon(&r.corners_px, MAGENTA, 1);
    }
    for m in &rec.markers {
        c.polygon(&m.corners, GREEN, thick);
        c.cross(m.corners[0], 3.0, RED);
        for p in &m.corners[1..] {
            c.cross(*p, 2.0, YELLOW);
        }
        let cx = m.corners.iter().map(|p| p[0]).sum::<f64>() / 4.0;
        let cy = m.corners.iter().map(|p| p[1]).sum::<f64>() / 4.0;
        if let (Some(p), Some(r), Some(t)) = (pose, m.rvec, m.tvec) {
            // axes of half the marker side, projected through the camera model (with distortion)
            let rot = matrix_from_rvec(&nalgebra::Vector3::new(r[0], r[1], r[2]));
            let t = nalgebra::Vector3::new(t[0], t[1], t[2]);
            let proj = |v: nalgebra::Vector3<f64>| {
                let q = rot * v + t;
                p.camera.project(&[q[0], q[1], q[2]])
            };
            let l = 0.5 * p.side_m;
            if let (Some(o), Some(x), Some(y), Some(z)) = (
                proj(nalgebra::Vector3::zeros()),
                proj(nalgebra::Vector3::new(l, 0.0, 0.0)),
                proj(nalgebra::Vector3::new(0.0, l, 0.0)),
                proj(nalgebra::Vector3::new(0.0, 0.0, l)),
            ) {
                c.axes(o, x, y, z, thick + 1);
            }
        }
        let label = m.id.to_string();
        let scale = 2;
        c.text([cx - (label.len() as f64) * 4.0 * scale as f64 / 2.0, cy - 5.0], &label, RED, scale);
    }
    let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "image".into());
    let out = dir.join(format!("{stem}.detect.png"));
    crate::io::write_atomic(&out, &c.encode_png()?)?;
    Ok(out)
}

/// Runs `touchdown detect`.
pub fn run(args: Args) -> Result<ExitCode> {
    let dict = Dictionary::predefined(&args.dict).map_err(|e| anyhow::anyhow!("--dict: {e}"))?;
    let pose = load_pose_setup(&args)?;
    let params = DetectorParams {
        corner_refinement: match args.refine {
            Refine::Subpix => CornerRefinement::Edges,
            Refine::None => CornerRefinement::None,
        },
        report_rejected: args.show_rejected && args.annotate.is_some(),
        ..DetectorParams::default()
    };
    let mut det = ArucoDetector::new(dict, params)?;
    let bar = indicatif::ProgressBar::new(args.images.len() as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:30} {pos}/{len} images {msg}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    if args.images.len() < 20 {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    let clock = if args.timing { Some(ThreadCpuClock::open()?) } else { None };
    let mut failures = 0usize;
    let stdout = std::io::stdout();
    for path in &args.images {
        bar.inc(1);
        let result = (|| -> Result<()> {
            let img = crate::io::load_gray(path)?;
            let (rec, _) = process(&mut det, pose.as_ref(), path, &img, args.repeat, clock.as_ref())?;
            use std::io::Write;
            let mut out = stdout.lock();
            if args.json {
                writeln!(out, "{}", serde_json::to_string(&rec)?)?;
            } else {
                writeln!(
                    out,
                    "{}: {}×{}, {} marker(s), {:.2} ms",
                    rec.image,
                    rec.width,
                    rec.height,
                    rec.markers.len(),
                    rec.elapsed_ms
                )?;
                if let Some(t) = &rec.thread_cpu_ms {
                    let ts: Vec<String> = t.iter().map(|v| format!("{v:.3}")).collect();
                    writeln!(out, "  thread CPU ms per run: {}", ts.join(" "))?;
                }
                for m in &rec.markers {
                    let cs: Vec<String> = m.corners.iter().map(|p| format!("({:.2}, {:.2})", p[0], p[1])).collect();
                    writeln!(out, "  id {:>4}  corners {}", m.id, cs.join(" "))?;
                    if let (Some(r), Some(t), Some(e)) = (m.rvec, m.tvec, m.reprojection_error_px) {
                        writeln!(
                            out,
                            "            rvec [{:.4}, {:.4}, {:.4}]  tvec [{:.4}, {:.4}, {:.4}] m  reprojection {:.3} px",
                            r[0], r[1], r[2], t[0], t[1], t[2], e
                        )?;
                    }
                }
            }
            if let Some(dir) = &args.annotate {
                annotate(dir, path, &img, &rec, &det, pose.as_ref())
                    .with_context(|| format!("cannot write the annotated image for {}", path.display()))?;
            }
            Ok(())
        })();
        if let Err(e) = result {
            failures += 1;
            bar.suspend(|| eprintln!("error: {e:#}"));
        }
    }
    bar.finish_and_clear();
    if failures > 0 {
        eprintln!("{failures} of {} image(s) could not be processed", args.images.len());
        return Ok(ExitCode::FAILURE);
    }
    Ok(ExitCode::SUCCESS)
}
