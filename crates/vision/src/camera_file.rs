//! Camera files, text in and text out: OpenCV FileStorage YAML and ROS `camera_info` YAML.
//!
//! **OpenCV FileStorage YAML** (what `cv::FileStorage` and OpenCV's calibration samples write):
//! a `%YAML:1.0` (OpenCV ≤ 4) or `%YAML 1.2` + `---` (OpenCV 5) header, then
//! `camera_matrix` and `distortion_coefficients` as `!!opencv-matrix` maps (`rows`, `cols`, `dt`,
//! `data`), `image_width`, `image_height`, and optionally `avg_reprojection_error`. Other keys
//! (`calibration_time`, `flags`, per-view extrinsics, …) are accepted and ignored. The distortion
//! may have 4, 5, 8, 12 or 14 coefficients; the model uses (k1, k2, p1, p2, k3), so the extra
//! rational/thin-prism/tilt coefficients must be zero (an error names the first non-zero one).
//!
//! **ROS `camera_info` YAML** (what `camera_calibration` / `camera_info_manager` write):
//! `image_width`, `image_height`, `camera_name`, `camera_matrix` {rows, cols, data},
//! `distortion_model` (`plumb_bob`; `rational_polynomial` is accepted when its extra three
//! coefficients are zero), `distortion_coefficients`, `rectification_matrix`,
//! `projection_matrix`. We write a monocular camera: R = I and P = [K | 0].
//!
//! The parser is our own, for the YAML subset these writers produce: block maps by indentation,
//! scalars (plain or quoted), flow sequences `[a, b, …]` that may span lines, `#` comments and
//! local tags such as `!!opencv-matrix`. Anything else is an error with its line number.
//! Errors name the field (`camera_matrix.data`, …) and the line when it helps.

use crate::camera::{CameraError, CameraModel};

/// Which flavour of camera file.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum CameraFileFormat {
    /// OpenCV FileStorage YAML (`!!opencv-matrix`).
    OpenCv,
    /// ROS `camera_info` YAML.
    Ros,
}

/// The content of a camera file.
#[derive(Clone, Debug, PartialEq)]
pub struct CameraFile {
    /// The camera.
    pub camera: CameraModel,
    /// `avg_reprojection_error` (px) when the file has one (OpenCV files written after a calibration).
    pub avg_reprojection_error_px: Option<f64>,
    /// `camera_name` of a ROS file.
    pub camera_name: Option<String>,
    /// Which format the file was in.
    pub format: CameraFileFormat,
}

/// Why a camera file could not be read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CameraFileError {
    /// The text is not in the YAML subset (see the module doc).
    #[error("line {line}: {message}")]
    Syntax {
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// A required field is absent.
    #[error("missing field `{field}`")]
    Missing {
        /// Dotted field name, e.g. `camera_matrix.data`.
        field: String,
    },
    /// A field is present but its value is unusable.
    #[error("field `{field}` (line {line}): {reason}")]
    BadField {
        /// Dotted field name.
        field: String,
        /// 1-based line number of the field.
        line: usize,
        /// What is wrong.
        reason: String,
    },
    /// Neither an OpenCV nor a ROS camera file.
    #[error(
        "not a camera file: neither OpenCV FileStorage YAML (camera_matrix: !!opencv-matrix) nor ROS camera_info YAML (distortion_model, camera_matrix)"
    )]
    UnknownFormat,
    /// The parameters are read but do not make a valid camera.
    #[error("invalid camera parameters: {0}")]
    Invalid(#[from] CameraError),
}

// ---------------------------------------------------------------------------------------------
// The YAML subset

#[derive(Clone, Debug, PartialEq)]
enum Value {
    Scalar(String),
    Seq(Vec<String>),
    Map(Vec<Entry>),
}

#[derive(Clone, Debug, PartialEq)]
struct Entry {
    key: String,
    line: usize,
    tag: Option<String>,
    value: Value,
}

struct Line {
    no: usize,
    indent: usize,
    text: String,
}

fn syntax(line: usize, message: impl Into<String>) -> CameraFileError {
    CameraFileError::Syntax { line, message: message.into() }
}

/// Removes a `#` comment that is not inside quotes.
fn strip_comment(s: &str) -> &str {
    let mut quote: Option<char> = None;
    for (i, c) in s.char_indices() {
        match (quote, c) {
            (None, '"' | '\'') => quote = Some(c),
            (Some(q), _) if c == q => quote = None,
            (None, '#') if i == 0 || s[..i].ends_with([' ', '\t']) => return &s[..i],
            _ => {}
        }
    }
    s
}

/// Logical lines: comments and directives removed, flow sequences joined onto one line.
fn logical_lines(text: &str) -> Result<Vec<Line>, CameraFileError> {
    let mut out: Vec<Line> = Vec::new();
    let mut open: Option<usize> = None; // index into `out` of a line with an unclosed '['
    for (i, raw) in text.lines().enumerate() {
        let no = i + 1;
        if raw[..raw.len() - raw.trim_start().len()].contains('\t') {
            return Err(syntax(no, "tab indentation is not allowed in YAML"));
        }
        let content = strip_comment(raw).trim_end();
        if let Some(k) = open {
            let l = &mut out[k];
            l.text.push(' ');
            l.text.push_str(content.trim());
            if content.contains(']') {
                open = None;
            }
            continue;
        }
        let trimmed = content.trim_start();
        if trimmed.is_empty() || trimmed.starts_with('%') || trimmed == "---" || trimmed == "..." {
            continue;
        }
        let indent = content.len() - trimmed.len();
        if opens_flow_sequence(trimmed) {
            open = Some(out.len());
        }
        out.push(Line { no, indent, text: trimmed.to_owned() });
    }
    if let Some(k) = open {
        return Err(syntax(out[k].no, "unterminated flow sequence `[`"));
    }
    Ok(out)
}

/// Whether the value of a `key: value` line is a flow sequence left open on this line
/// (a `[` inside a quoted scalar does not count).
fn opens_flow_sequence(line: &str) -> bool {
    let Some(i) = line.find(": ") else { return false };
    let mut value = line[i + 2..].trim_start();
    if let Some(t) = value.strip_prefix("!!") {
        value = t.find(' ').map_or("", |e| t[e..].trim_start());
    }
    value.starts_with('[') && !value.contains(']')
}

fn unquote(s: &str) -> String {
    let s = s.trim();
    if s.len() >= 2 && ((s.starts_with('"') && s.ends_with('"')) || (s.starts_with('\'') && s.ends_with('\''))) {
        s[1..s.len() - 1].to_owned()
    } else {
        s.to_owned()
    }
}

fn parse_map(lines: &[Line], pos: &mut usize, indent: usize) -> Result<Vec<Entry>, CameraFileError> {
    let mut entries = Vec::new();
    while let Some(l) = lines.get(*pos) {
        if l.indent < indent {
            break;
        }
        if l.indent > indent {
            return Err(syntax(l.no, "unexpected indentation"));
        }
        if l.text.starts_with("- ") || l.text == "-" {
            return Err(syntax(l.no, "block sequences (`- item`) are not supported; use `[a, b, ...]`"));
        }
        let (key, rest) = match l
            .text
            .find(": ")
            .map(|i| (i, i + 2))
            .or_else(|| l.text.strip_suffix(':').map(|k| (k.len(), l.text.len())))
        {
            Some((k, r)) => (unquote(&l.text[..k]), l.text[r..].trim()),
            None => return Err(syntax(l.no, format!("expected `key: value`, found `{}`", l.text))),
        };
        if key.is_empty() {
            return Err(syntax(l.no, "empty key"));
        }
        let no = l.no;
        *pos += 1;
        let (tag, rest) = if let Some(t) = rest.strip_prefix("!!") {
            let end = t.find(' ').unwrap_or(t.len());
            (Some(t[..end].to_owned()), t[end..].trim())
        } else {
            (None, rest)
        };
        let value = if rest.is_empty() {
            match lines.get(*pos) {
                Some(next) if next.indent > indent => Value::Map(parse_map(lines, pos, next.indent)?),
                _ => Value::Scalar(String::new()),
            }
        } else if let Some(inner) = rest.strip_prefix('[') {
            let inner = inner.strip_suffix(']').ok_or_else(|| syntax(no, "text after the closing `]`"))?;
            let items: Vec<String> =
                inner.split(',').map(|s| s.trim()).filter(|s| !s.is_empty()).map(unquote).collect();
            Value::Seq(items)
        } else if rest.starts_with('{') {
            return Err(syntax(no, "flow maps (`{...}`) are not supported"));
        } else {
            Value::Scalar(unquote(rest))
        };
        if entries.iter().any(|e: &Entry| e.key == key) {
            return Err(syntax(no, format!("duplicate key `{key}`")));
        }
        entries.push(Entry { key, line: no, tag, value });
    }
    Ok(entries)
}

fn parse_yaml(text: &str) -> Result<Vec<Entry>, CameraFileError> {
    let lines = logical_lines(text)?;
    let mut pos = 0;
    let indent = lines.first().map_or(0, |l| l.indent);
    let map = parse_map(&lines, &mut pos, indent)?;
    if let Some(l) = lines.get(pos) {
        return Err(syntax(l.no, "unexpected indentation"));
    }
    Ok(map)
}

// ---------------------------------------------------------------------------------------------
// Typed field access

fn find<'a>(map: &'a [Entry], key: &str) -> Option<&'a Entry> {
    map.iter().find(|e| e.key == key)
}

fn require<'a>(map: &'a [Entry], prefix: &str, key: &str) -> Result<&'a Entry, CameraFileError> {
    find(map, key).ok_or_else(|| CameraFileError::Missing { field: join(prefix, key) })
}

fn join(prefix: &str, key: &str) -> String {
    if prefix.is_empty() { key.to_owned() } else { format!("{prefix}.{key}") }
}

fn bad(field: &str, line: usize, reason: impl Into<String>) -> CameraFileError {
    CameraFileError::BadField { field: field.to_owned(), line, reason: reason.into() }
}

fn scalar<'a>(e: &'a Entry, field: &str) -> Result<&'a str, CameraFileError> {
    match &e.value {
        Value::Scalar(s) if !s.is_empty() => Ok(s),
        _ => Err(bad(field, e.line, "expected a single value")),
    }
}

fn number(s: &str, field: &str, line: usize) -> Result<f64, CameraFileError> {
    let v: f64 = s.parse().map_err(|_| bad(field, line, format!("`{s}` is not a number")))?;
    if !v.is_finite() {
        return Err(bad(field, line, format!("`{s}` is not finite")));
    }
    Ok(v)
}

fn float_field(map: &[Entry], prefix: &str, key: &str) -> Result<f64, CameraFileError> {
    let field = join(prefix, key);
    let e = require(map, prefix, key)?;
    number(scalar(e, &field)?, &field, e.line)
}

fn size_field(map: &[Entry], key: &str) -> Result<u32, CameraFileError> {
    let e = require(map, "", key)?;
    let s = scalar(e, key)?;
    match s.parse::<u32>() {
        Ok(v) if v > 0 => Ok(v),
        _ => Err(bad(key, e.line, format!("`{s}` is not a positive integer"))),
    }
}

/// A matrix map {rows, cols, [dt,] data}; returns (rows, cols, row-major data).
fn matrix_field(map: &[Entry], key: &str) -> Result<(usize, usize, Vec<f64>, usize), CameraFileError> {
    let e = require(map, "", key)?;
    let Value::Map(m) = &e.value else {
        return Err(bad(key, e.line, "expected a matrix with rows, cols and data"));
    };
    let dim = |k: &str| -> Result<usize, CameraFileError> {
        let field = join(key, k);
        let d = require(m, key, k)?;
        let s = scalar(d, &field)?;
        s.parse::<usize>().map_err(|_| bad(&field, d.line, format!("`{s}` is not a non-negative integer")))
    };
    let (rows, cols) = (dim("rows")?, dim("cols")?);
    let field = join(key, "data");
    let d = require(m, key, "data")?;
    let Value::Seq(items) = &d.value else {
        return Err(bad(&field, d.line, "expected a sequence `[a, b, ...]`"));
    };
    let data = items.iter().map(|s| number(s, &field, d.line)).collect::<Result<Vec<f64>, _>>()?;
    if data.len() != rows * cols {
        return Err(bad(&field, d.line, format!("{} values for a {rows}×{cols} matrix", data.len())));
    }
    Ok((rows, cols, data, e.line))
}

fn camera_matrix(map: &[Entry]) -> Result<[f64; 4], CameraFileError> {
    let (rows, cols, k, line) = matrix_field(map, "camera_matrix")?;
    if (rows, cols) != (3, 3) {
        return Err(bad("camera_matrix", line, format!("expected 3×3, found {rows}×{cols}")));
    }
    if k[1] != 0.0 {
        return Err(bad("camera_matrix", line, format!("skew {} is not supported (must be 0)", k[1])));
    }
    if k[3] != 0.0 || k[6] != 0.0 || k[7] != 0.0 || k[8] != 1.0 {
        return Err(bad("camera_matrix", line, "expected the form [fx, 0, cx; 0, fy, cy; 0, 0, 1]"));
    }
    Ok([k[0], k[4], k[2], k[5]])
}

const DIST_NAMES: [&str; 14] =
    ["k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6", "s1", "s2", "s3", "s4", "tau_x", "tau_y"];

fn distortion(map: &[Entry]) -> Result<[f64; 5], CameraFileError> {
    let key = "distortion_coefficients";
    let (rows, cols, d, line) = matrix_field(map, key)?;
    if rows != 1 && cols != 1 {
        return Err(bad(key, line, format!("expected a vector, found {rows}×{cols}")));
    }
    if ![4, 5, 8, 12, 14].contains(&d.len()) {
        return Err(bad(key, line, format!("{} coefficients; OpenCV uses 4, 5, 8, 12 or 14", d.len())));
    }
    if let Some(i) = (5..d.len()).find(|&i| d[i] != 0.0) {
        return Err(bad(
            key,
            line,
            format!(
                "coefficient {} = {} is not supported (the model uses k1, k2, p1, p2, k3; the others must be 0)",
                DIST_NAMES[i], d[i]
            ),
        ));
    }
    Ok([d[0], d[1], d[2], d[3], d.get(4).copied().unwrap_or(0.0)])
}

/// Which format a parsed file is in.
fn format_of(map: &[Entry]) -> Option<CameraFileFormat> {
    let cm = find(map, "camera_matrix")?;
    if cm.tag.as_deref() == Some("opencv-matrix") {
        Some(CameraFileFormat::OpenCv)
    } else if find(map, "distortion_model").is_some() || matches!(&cm.value, Value::Map(m) if find(m, "dt").is_none()) {
        Some(CameraFileFormat::Ros)
    } else {
        None
    }
}

/// Detects the format of a camera file (`None` when it is neither, or not parseable).
pub fn detect_format(text: &str) -> Option<CameraFileFormat> {
    format_of(&parse_yaml(text).ok()?)
}

/// Reads a camera file in either format (detected from its content).
pub fn parse_camera_file(text: &str) -> Result<CameraFile, CameraFileError> {
    let map = parse_yaml(text)?;
    match format_of(&map) {
        Some(CameraFileFormat::OpenCv) => opencv_from_map(&map),
        Some(CameraFileFormat::Ros) => ros_from_map(&map),
        None if find(&map, "camera_matrix").is_none() => {
            Err(CameraFileError::Missing { field: "camera_matrix".into() })
        }
        None => Err(CameraFileError::UnknownFormat),
    }
}

/// Reads an OpenCV FileStorage YAML camera file.
pub fn parse_opencv_yaml(text: &str) -> Result<CameraFile, CameraFileError> {
    opencv_from_map(&parse_yaml(text)?)
}

/// Reads a ROS `camera_info` YAML camera file.
pub fn parse_ros_yaml(text: &str) -> Result<CameraFile, CameraFileError> {
    ros_from_map(&parse_yaml(text)?)
}

fn opencv_from_map(map: &[Entry]) -> Result<CameraFile, CameraFileError> {
    for key in ["camera_matrix", "distortion_coefficients"] {
        let e = require(map, "", key)?;
        if e.tag.as_deref() != Some("opencv-matrix") {
            return Err(bad(key, e.line, "expected an `!!opencv-matrix`"));
        }
    }
    let [fx, fy, cx, cy] = camera_matrix(map)?;
    let dist = distortion(map)?;
    let (width, height) = (size_field(map, "image_width")?, size_field(map, "image_height")?);
    let avg = match find(map, "avg_reprojection_error") {
        None => None,
        Some(_) => {
            let v = float_field(map, "", "avg_reprojection_error")?;
            if v < 0.0 {
                let line = find(map, "avg_reprojection_error").map_or(0, |e| e.line);
                return Err(bad("avg_reprojection_error", line, "must be ≥ 0"));
            }
            Some(v)
        }
    };
    Ok(CameraFile {
        camera: CameraModel::new(fx, fy, cx, cy, dist, width, height)?,
        avg_reprojection_error_px: avg,
        camera_name: None,
        format: CameraFileFormat::OpenCv,
    })
}

fn ros_from_map(map: &[Entry]) -> Result<CameraFile, CameraFileError> {
    let model = require(map, "", "distortion_model")?;
    let name = scalar(model, "distortion_model")?;
    if name != "plumb_bob" && name != "rational_polynomial" {
        return Err(bad("distortion_model", model.line, format!("`{name}` is not supported (plumb_bob)")));
    }
    let [fx, fy, cx, cy] = camera_matrix(map)?;
    let dist = distortion(map)?;
    // R and P are optional for reading (a monocular camera), but must be well formed when present
    for (key, shape) in [("rectification_matrix", (3, 3)), ("projection_matrix", (3, 4))] {
        if find(map, key).is_some() {
            let (r, c, _, line) = matrix_field(map, key)?;
            if (r, c) != shape {
                return Err(bad(key, line, format!("expected {}×{}, found {r}×{c}", shape.0, shape.1)));
            }
        }
    }
    let camera_name = find(map, "camera_name").and_then(|e| match &e.value {
        Value::Scalar(s) if !s.is_empty() => Some(s.clone()),
        _ => None,
    });
    Ok(CameraFile {
        camera: CameraModel::new(
            fx,
            fy,
            cx,
            cy,
            dist,
            size_field(map, "image_width")?,
            size_field(map, "image_height")?,
        )?,
        avg_reprojection_error_px: None,
        camera_name,
        format: CameraFileFormat::Ros,
    })
}

// ---------------------------------------------------------------------------------------------
// Writers

/// Shortest decimal text that reads back to the same f64 (Rust's `{:?}`), e.g. `293.35`, `0.0`,
/// `1e-5`; `cv::FileStorage` and YAML readers parse it with strtod.
fn num_text(v: f64) -> String {
    format!("{v:?}")
}

fn list(values: &[f64]) -> String {
    values.iter().map(|&v| num_text(v)).collect::<Vec<_>>().join(", ")
}

/// Writes an OpenCV FileStorage YAML camera file (`%YAML:1.0`, as OpenCV 4 writes and every
/// OpenCV version reads), with `avg_reprojection_error` when given.
pub fn write_opencv_yaml(camera: &CameraModel, avg_reprojection_error_px: Option<f64>) -> String {
    let c = camera;
    let mut s = String::from("%YAML:1.0\n---\n");
    s += &format!("image_width: {}\nimage_height: {}\n", c.width, c.height);
    s += "camera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n";
    s += &format!("   data: [ {} ]\n", list(&[c.fx, 0.0, c.cx, 0.0, c.fy, c.cy, 0.0, 0.0, 1.0]));
    s += "distortion_coefficients: !!opencv-matrix\n   rows: 5\n   cols: 1\n   dt: d\n";
    s += &format!("   data: [ {} ]\n", list(&c.dist));
    if let Some(e) = avg_reprojection_error_px {
        s += &format!("avg_reprojection_error: {}\n", num_text(e));
    }
    s
}

/// Writes a ROS `camera_info` YAML camera file for a monocular camera (R = I, P = [K | 0]).
/// `camera_name` must be a plain word (letters, digits, `_`, `-`, `/`); anything else is quoted.
pub fn write_ros_yaml(camera: &CameraModel, camera_name: &str) -> String {
    let c = camera;
    let plain =
        !camera_name.is_empty() && camera_name.chars().all(|ch| ch.is_ascii_alphanumeric() || "_-/".contains(ch));
    let name = if plain { camera_name.to_owned() } else { format!("\"{}\"", camera_name.replace(['"', '\\'], "_")) };
    let mut s = String::new();
    s += &format!("image_width: {}\nimage_height: {}\ncamera_name: {name}\n", c.width, c.height);
    s += "camera_matrix:\n  rows: 3\n  cols: 3\n";
    s += &format!("  data: [{}]\n", list(&[c.fx, 0.0, c.cx, 0.0, c.fy, c.cy, 0.0, 0.0, 1.0]));
    s += "distortion_model: plumb_bob\n";
    s += "distortion_coefficients:\n  rows: 1\n  cols: 5\n";
    s += &format!("  data: [{}]\n", list(&c.dist));
    s += "rectification_matrix:\n  rows: 3\n  cols: 3\n";
    s += &format!("  data: [{}]\n", list(&[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]));
    s += "projection_matrix:\n  rows: 3\n  cols: 4\n";
    s += &format!("  data: [{}]\n", list(&[c.fx, 0.0, c.cx, 0.0, 0.0, c.fy, c.cy, 0.0, 0.0, 0.0, 1.0, 0.0]));
    s
}
