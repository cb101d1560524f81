//! `touchdown marker`: a marker image identical to `cv2.aruco.generateImageMarker`, or a printable
//! SVG helipad at physical size.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use touchdown_vision::dictionary::Dictionary;
use touchdown_vision::marker::{helipad_svg, render_marker};

use crate::io;

/// Arguments of `touchdown marker`.
#[derive(clap::Args, Debug)]
#[command(after_help = "Examples:\n  \
    touchdown marker --dict 5x5_1000 --id 68 --pixels 600 -o marker68.png\n  \
    touchdown marker --dict 5x5_1000 --id 68 --size-mm 1000 --svg -o helipad.svg\n  \
    touchdown marker --dict apriltag_36h11 --id 3 --pixels 97 --border-bits 2 -o tag3.png\n\n\
    The PNG equals cv2.aruco.generateImageMarker(dict, id, pixels, borderBits) pixel for pixel.\n\
    The SVG is to scale in millimetres: --size-mm is the outer side of the black border (the\n\
    marker length to give `detect --marker-size`, in metres), surrounded by a white quiet zone,\n\
    crop marks and a size label.")]
pub struct Args {
    /// Dictionary (`5x5_1000` or `DICT_5X5_1000`, case-insensitive; all OpenCV predefined ones).
    #[arg(long, default_value = "5x5_1000")]
    pub dict: String,
    /// Marker id (0 to the dictionary's size − 1).
    #[arg(long, default_value_t = 68)]
    pub id: u32,
    /// PNG side in pixels, border included (default 600).
    #[arg(long, conflicts_with_all = ["svg", "size_mm"])]
    pub pixels: Option<usize>,
    /// Write an SVG helipad instead of a PNG (also chosen by an `.svg` output name).
    #[arg(long)]
    pub svg: bool,
    /// SVG only: marker side in millimetres, outer edge of the black border (default 1000).
    #[arg(long)]
    pub size_mm: Option<f64>,
    /// SVG only: white quiet zone around the marker in millimetres (default: one cell, i.e.
    /// size / (bits + 2)).
    #[arg(long)]
    pub quiet_zone_mm: Option<f64>,
    /// SVG only: extra text appended to the size label.
    #[arg(long, default_value = "")]
    pub label: String,
    /// Black border width in cells (PNG; OpenCV's borderBits, ≥ 1). The SVG always has 1.
    #[arg(long, default_value_t = 1)]
    pub border_bits: usize,
    /// Output file (`.png`, or `.svg` with `--svg`).
    #[arg(short, long)]
    pub output: PathBuf,
}

/// Runs `touchdown marker`.
pub fn run(args: Args) -> Result<ExitCode> {
    let dict = Dictionary::predefined(&args.dict)?;
    let svg =
        args.svg || args.size_mm.is_some() || args.output.extension().is_some_and(|e| e.eq_ignore_ascii_case("svg"));
    if svg {
        if args.pixels.is_some() {
            bail!("--pixels is for PNG output; an SVG is sized with --size-mm");
        }
        if args.border_bits != 1 {
            bail!("the SVG helipad has a 1-cell border; --border-bits applies to PNG output only");
        }
        let size_mm = args.size_mm.unwrap_or(1000.0);
        let cells = dict.marker_size() + 2;
        let quiet_mm = args.quiet_zone_mm.unwrap_or(size_mm / cells as f64);
        let text = helipad_svg(dict, args.id, size_mm / 1000.0, quiet_mm / 1000.0, &args.label)
            .with_context(|| format!("cannot draw {} id {}", dict.name(), args.id))?;
        io::write_atomic(&args.output, text.as_bytes())?;
        eprintln!(
            "wrote {} ({} id {}, {size_mm} mm marker, {quiet_mm:.1} mm quiet zone; print at 100 % scale)",
            args.output.display(),
            dict.name(),
            args.id
        );
    } else {
        if args.quiet_zone_mm.is_some() || !args.label.is_empty() {
            bail!("--quiet-zone-mm and --label are for SVG output (--svg)");
        }
        let pixels = args.pixels.unwrap_or(600);
        let img = render_marker(dict, args.id, pixels, args.border_bits)
            .with_context(|| format!("cannot render {} id {}", dict.name(), args.id))?;
        io::save_png(&args.output, &img)?;
        eprintln!("wrote {} ({} id {}, {pixels}×{pixels} px)", args.output.display(), dict.name(), args.id);
    }
    Ok(ExitCode::SUCCESS)
}
