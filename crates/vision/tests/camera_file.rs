//! Camera files: files written by OpenCV itself (cv2.FileStorage, OpenCV 5.1) and OpenCV's own
//! tutorial file; write → read round trips in both formats; malformed and missing fields give
//! errors that name the field; and (when the peers venv exists) OpenCV reads what we write.
#![allow(clippy::unwrap_used)] // tests: a panic is the failure report
#![allow(clippy::excessive_precision)] // literals copied verbatim from the files they check

#[path = "../../../tools/testkit/peers_python.rs"]
mod peers_python;
use peers_python::peers_python;
use std::path::PathBuf;
use touchdown_vision::camera::CameraModel;
use touchdown_vision::camera_file::*;

fn paper_camera() -> CameraModel {
    CameraModel::new(293.35, 293.31, 319.64, 239.64, [16.44e-4, 35.89e-4, 6.35e-4, -6.35e-4, 100.7e-4], 640, 480)
        .unwrap()
}

#[test]
fn reads_a_file_written_by_cv2_filestorage() {
    // OpenCV 5.1 writes `%YAML 1.2` + `---`, a 1×5 distortion row and wraps long data lines
    let f = parse_camera_file(include_str!("data/camera/opencv_filestorage.yml")).unwrap();
    assert_eq!(f.format, CameraFileFormat::OpenCv);
    assert_eq!(f.camera, paper_camera(), "OpenCV writes 17 significant digits: exact round trip");
    assert_eq!(f.avg_reprojection_error_px, Some(0.1834));
    let f8 = parse_camera_file(include_str!("data/camera/opencv_filestorage_8coef.yml")).unwrap();
    assert_eq!(f8.camera, paper_camera(), "8×1 distortion with zero rational terms");
}

#[test]
fn reads_opencv_tutorial_camera_params() {
    // `%YAML:1.0`, 5×1 distortion, data wrapped over lines, no image size in the file
    let err = parse_camera_file(include_str!("data/camera/opencv_tutorial_camera_params.yml")).unwrap_err();
    assert_eq!(err, CameraFileError::Missing { field: "image_width".into() }, "{err}");
    // with the size the tutorials use (640×480) appended it reads
    let text = format!(
        "{}image_width: 640\nimage_height: 480\n",
        include_str!("data/camera/opencv_tutorial_camera_params.yml")
    );
    let f = parse_camera_file(&text).unwrap();
    let c = f.camera;
    assert_eq!((c.fx, c.fy, c.cx, c.cy), (628.158, 628.156, 324.099, 260.908));
    // a bracket or a hash inside a quoted string is text, not a sequence or a comment
    let quoted = format!("{text}info: \"see [notes # 3\"\nflags: 0\n");
    assert_eq!(parse_camera_file(&quoted).unwrap().camera, c);
    assert_eq!(c.dist, [0.0995485, -0.206384, 0.00754589, 0.00336531, 0.0]);
    assert_eq!(f.avg_reprojection_error_px, None);
}

#[test]
fn reads_a_calibration_written_by_opencvs_sample() {
    // OpenCV's calibration sample output: calibration_time, flags and info keys, scientific notation
    let f = parse_camera_file(include_str!("data/camera/opencv_tutorial_camera_charuco.yml")).unwrap();
    let c = f.camera;
    assert_eq!((c.width, c.height), (640, 480));
    assert_eq!((c.fx, c.cy), (4.5251072219637672e+02, 2.7775155919135995e+02));
    assert_eq!(c.dist[4], 2.9542589406810080e+00);
    assert_eq!(f.avg_reprojection_error_px, Some(1.8234905535936044e-01));
    // this real lens has a large k3: the model must still invert over the whole image
    for px in [[0.0, 0.0], [639.0, 0.0], [0.0, 479.0], [639.0, 479.0], [320.0, 240.0]] {
        let [x, y] = c.undistort_pixel(px).unwrap();
        let back = c.project(&[x, y, 1.0]).unwrap();
        // 1e-9 px: the stopping rule is ≈ 1e-11 px
        assert!((back[0] - px[0]).abs() < 1e-9 && (back[1] - px[1]).abs() < 1e-9);
    }
}

#[test]
fn opencv_round_trip_is_exact() {
    for cam in [
        paper_camera(),
        CameraModel::new(600.0, 605.0, 641.3, 478.9, [-0.35, 0.12, 1.5e-3, -2.0e-3, 0.0], 1280, 960).unwrap(),
        CameraModel::new(1e-3, 1e7, -3.0, 1e-300, [1e-17, -0.0, 3.0e5, 0.1 + 0.2, -1e-5], 1, 65535).unwrap(),
    ] {
        for avg in [None, Some(0.0), Some(0.123456789012345)] {
            let text = write_opencv_yaml(&cam, avg);
            assert!(text.starts_with("%YAML:1.0\n"));
            let f = parse_camera_file(&text).unwrap();
            assert_eq!((f.camera, f.avg_reprojection_error_px, f.format), (cam, avg, CameraFileFormat::OpenCv));
        }
    }
}

#[test]
fn ros_round_trip_is_exact() {
    let cam = paper_camera();
    for name in ["narrow_stereo", "touchdown cam: \"a\""] {
        let text = write_ros_yaml(&cam, name);
        let f = parse_camera_file(&text).unwrap();
        assert_eq!(f.format, CameraFileFormat::Ros);
        assert_eq!(f.camera, cam);
        assert!(f.camera_name.is_some());
    }
    assert_eq!(
        parse_ros_yaml(&write_ros_yaml(&cam, "narrow_stereo")).unwrap().camera_name.as_deref(),
        Some("narrow_stereo")
    );
}

#[test]
fn reads_a_ros_file_as_camera_calibration_writes_it() {
    // the layout of ROS camera_calibration's ost.yaml (comments and integer zeros included)
    let text = "# written by camera_calibration\nimage_width: 640\nimage_height: 480\ncamera_name: narrow_stereo\n\
camera_matrix:\n  rows: 3\n  cols: 3\n  data: [628.158, 0, 324.099,\n         0, 628.156, 260.908,\n         0, 0, 1]\n\
distortion_model: plumb_bob\ndistortion_coefficients:\n  rows: 1\n  cols: 5\n  data: [0.0995485, -0.206384, 0.00754589, 0.00336531, 0]\n\
rectification_matrix:\n  rows: 3\n  cols: 3\n  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]\n\
projection_matrix:\n  rows: 3\n  cols: 4\n  data: [628.158, 0, 324.099, 0, 0, 628.156, 260.908, 0, 0, 0, 1, 0]\n";
    let f = parse_camera_file(text).unwrap();
    assert_eq!(f.format, CameraFileFormat::Ros);
    assert_eq!(f.camera.fx, 628.158);
    assert_eq!(f.camera.dist[4], 0.0);
}

/// Replaces `from` by `to` in a valid OpenCV file and returns the parse error.
fn opencv_error(from: &str, to: &str) -> CameraFileError {
    let good = write_opencv_yaml(&paper_camera(), Some(0.2));
    assert!(good.contains(from), "{from}");
    parse_camera_file(&good.replacen(from, to, 1)).unwrap_err()
}

fn field_of(e: &CameraFileError) -> String {
    match e {
        CameraFileError::Missing { field } | CameraFileError::BadField { field, .. } => field.clone(),
        other => panic!("expected a field error, got {other:?}"),
    }
}

#[test]
fn malformed_or_missing_fields_are_named() {
    assert_eq!(field_of(&opencv_error("image_width: 640\n", "")), "image_width");
    assert_eq!(field_of(&opencv_error("image_height: 480", "image_height: -3")), "image_height");
    assert_eq!(field_of(&opencv_error("image_height: 480", "image_height: 0")), "image_height");
    assert_eq!(field_of(&opencv_error("293.35, 0.0,", "293.35, zero,")), "camera_matrix.data");
    assert_eq!(field_of(&opencv_error("293.35, 0.0,", "293.35,")), "camera_matrix.data");
    assert_eq!(field_of(&opencv_error("293.35, 0.0,", "293.35, .nan,")), "camera_matrix.data");
    assert_eq!(field_of(&opencv_error("293.35, 0.0,", "293.35, 0.5,")), "camera_matrix", "skew");
    assert_eq!(field_of(&opencv_error("   rows: 3\n", "")), "camera_matrix.rows");
    assert_eq!(field_of(&opencv_error("   rows: 5\n", "   rows: 6\n")), "distortion_coefficients.data", "count");
    let six = write_opencv_yaml(&paper_camera(), None).replacen("rows: 5", "rows: 6", 1).replacen(
        ", 0.01007 ]",
        ", 0.01007, 0.0 ]",
        1,
    );
    let e = parse_camera_file(&six).unwrap_err();
    assert_eq!(field_of(&e), "distortion_coefficients", "6 is not an OpenCV count: {e}");
    assert_eq!(
        field_of(&opencv_error("avg_reprojection_error: 0.2", "avg_reprojection_error: x")),
        "avg_reprojection_error"
    );
    assert_eq!(
        field_of(&opencv_error("avg_reprojection_error: 0.2", "avg_reprojection_error: -1")),
        "avg_reprojection_error"
    );
    let e = opencv_error("camera_matrix: !!opencv-matrix\n", "camera_matrix: !!opencv-matrix\n   rows: 3\n");
    assert!(matches!(e, CameraFileError::Syntax { .. }), "{e}");
    // fx = 0 is read but invalid
    let e = opencv_error("data: [ 293.35,", "data: [ 0.0,");
    assert!(matches!(e, CameraFileError::Invalid(_)), "{e}");
}

#[test]
fn non_zero_extra_coefficients_are_refused_by_name() {
    let text = include_str!("data/camera/opencv_filestorage_8coef.yml").replacen("0., 0., 0. ]", "0., 0.25, 0. ]", 1);
    let e = parse_camera_file(&text).unwrap_err();
    assert_eq!(field_of(&e), "distortion_coefficients");
    assert!(e.to_string().contains("k5"), "{e}");
    // 4 coefficients (k3 absent) are accepted
    let text =
        write_opencv_yaml(&paper_camera(), None).replacen("rows: 5", "rows: 4", 1).replacen(", 0.01007 ]", " ]", 1);
    assert_eq!(parse_camera_file(&text).unwrap().camera.dist[4], 0.0);
}

#[test]
fn syntax_errors_have_line_numbers_and_garbage_is_not_a_camera() {
    let e = parse_camera_file("%YAML:1.0\nimage_width: 640\n  oops: 1\n").unwrap_err();
    assert!(matches!(e, CameraFileError::Syntax { line: 3, .. }), "{e}");
    let e = parse_camera_file("camera_matrix: !!opencv-matrix\n   data: [ 1, 2\n").unwrap_err();
    assert!(matches!(e, CameraFileError::Syntax { line: 2, .. }), "{e}");
    assert!(parse_camera_file("just some text").is_err());
    assert!(parse_camera_file("").is_err());
    assert!(parse_camera_file("\u{0}\u{1}binary\u{fffd}").is_err());
    assert_eq!(parse_camera_file("image_width: 3\ncamera_matrix: 7\n").unwrap_err(), CameraFileError::UnknownFormat);
    assert_eq!(detect_format("foo: 1"), None);
    let ros = write_ros_yaml(&paper_camera(), "x").replace("plumb_bob", "equidistant");
    assert_eq!(field_of(&parse_camera_file(&ros).unwrap_err()), "distortion_model");
    let ros = write_ros_yaml(&paper_camera(), "x").replace("rows: 3\n  cols: 4", "rows: 3\n  cols: 3");
    assert!(parse_camera_file(&ros).is_err(), "projection_matrix with 12 values declared 3×3");
}

/// OpenCV's own reader (cv2.FileStorage) reads our OpenCV file and our ROS file (plain YAML maps)
/// to the same numbers, bit for bit.
#[test]
fn cv2_filestorage_reads_what_we_write() {
    let Some(python) = peers_python() else { return };
    let cam = CameraModel::new(293.35, 293.31, 319.64, 239.64, [16.44e-4, 35.89e-4, 6.35e-4, -6.35e-4, 1e-5], 640, 480)
        .unwrap();
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"));
    let ocv = dir.join("touchdown_camera_file_opencv.yml");
    let ros = dir.join("touchdown_camera_file_ros.yaml");
    std::fs::write(&ocv, write_opencv_yaml(&cam, Some(0.25))).unwrap();
    // cv::FileStorage needs a %YAML directive to recognise YAML
    std::fs::write(&ros, format!("%YAML:1.0\n---\n{}", write_ros_yaml(&cam, "touchdown"))).unwrap();
    let script = r#"
import sys, cv2
fs = cv2.FileStorage(sys.argv[1], cv2.FILE_STORAGE_READ)
k = fs.getNode("camera_matrix").mat(); d = fs.getNode("distortion_coefficients").mat().ravel()
print(*[repr(float(v)) for v in (k[0,0], k[1,1], k[0,2], k[1,2], *d)], int(fs.getNode("image_width").real()),
      int(fs.getNode("image_height").real()), repr(fs.getNode("avg_reprojection_error").real()))
fs = cv2.FileStorage(sys.argv[2], cv2.FILE_STORAGE_READ)
k = [fs.getNode("camera_matrix").getNode("data").at(i).real() for i in range(9)]
d = [fs.getNode("distortion_coefficients").getNode("data").at(i).real() for i in range(5)]
print(*[repr(float(v)) for v in (k[0], k[4], k[2], k[5], *d)], int(fs.getNode("image_width").real()),
      int(fs.getNode("image_height").real()), fs.getNode("distortion_model").string())
"#;
    let out = std::process::Command::new(&python).arg("-c").arg(script).arg(&ocv).arg(&ros).output().unwrap();
    assert!(out.status.success(), "python failed: {}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8(out.stdout).unwrap();
    let lines: Vec<Vec<&str>> = text.lines().map(|l| l.split_whitespace().collect()).collect();
    for (k, l) in lines.iter().enumerate() {
        let v: Vec<f64> = l[..9].iter().map(|s| s.parse().unwrap()).collect();
        assert_eq!(
            v,
            [cam.fx, cam.fy, cam.cx, cam.cy, cam.dist[0], cam.dist[1], cam.dist[2], cam.dist[3], cam.dist[4]],
            "file {k}"
        );
        assert_eq!((l[9], l[10]), ("640", "480"));
    }
    assert_eq!(lines[0][11], "0.25");
    assert_eq!(lines[1][11], "plumb_bob");
}
