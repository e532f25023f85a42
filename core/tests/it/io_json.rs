//! The `gtpfa.grasps` JSON format.

#![allow(clippy::unwrap_used)]

use gtpfa::error::{Error, Location};
use gtpfa::grasp::Grasp;
use gtpfa::io::{GraspFrame, read_grasps_json, write_grasps_json};
use gtpfa::math::{Pose, Vec3};

use crate::support::Rng;

fn random_grasps(seed: u64, n: usize) -> Vec<Grasp> {
    let mut rng = Rng(seed);
    (0..n)
        .map(|i| {
            let q = rng.rough_quat();
            let t = Vec3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1e-6, 1e6));
            Grasp {
                score: rng.range(-5.0, 5.0),
                depth: rng.range(-0.01, 0.04),
                height: rng.range(0.0, 0.03),
                object_id: i as i32 * 7919 - 1000,
                ..Grasp::new(Pose::from_parts(t, q), rng.range(0.0, 0.1))
            }
        })
        .collect()
}

#[test]
fn round_trip_is_exact_in_both_frames() {
    for (seed, frame) in [(1, GraspFrame::Object), (2, GraspFrame::World)] {
        let grasps = random_grasps(seed, 300);
        let text = write_grasps_json(&grasps, frame);
        let back = read_grasps_json(&text).unwrap();
        assert_eq!(back.frame, Some(frame));
        assert_eq!(back.grasps, grasps, "values must survive bit for bit");
        // The exact text is stable too.
        assert_eq!(write_grasps_json(&back.grasps, frame), text);
    }
}

#[test]
fn written_document_shape() {
    let g = Grasp { score: 0.9, ..Grasp::new(Pose::from_translation(Vec3::new(0.0, 0.0, 0.1)), 0.06) };
    let text = write_grasps_json(&[g, g], GraspFrame::Object);
    let expected_line = r#"{"pose":{"rotation":[0.0,0.0,0.0,1.0],"translation":[0.0,0.0,0.1]},"width":0.06,"depth":0.02,"height":0.02,"score":0.9,"object_id":-1}"#;
    assert_eq!(
        text,
        format!(
            "{{\"format\": \"gtpfa.grasps\", \"version\": 1, \"frame\": \"object\", \"grasps\": [\n  {expected_line},\n  {expected_line}\n]}}\n"
        )
    );
    // An empty list is a valid document.
    let empty = write_grasps_json(&[], GraspFrame::World);
    assert_eq!(read_grasps_json(&empty).unwrap().grasps, vec![]);
}

#[test]
fn bare_arrays_and_grasp_serde_form_are_accepted() {
    let grasps = random_grasps(3, 5);
    // `Grasp`'s own serde output (which includes the pose's `padding`).
    let text = serde_json::to_string(&grasps).unwrap();
    assert!(text.contains("padding"));
    let back = read_grasps_json(&text).unwrap();
    assert_eq!(back.frame, None);
    assert_eq!(back.grasps, grasps);

    // Minimal hand-written grasp: defaults fill in.
    let back =
        read_grasps_json(r#"[{"pose": {"translation": [1, 2, 3], "rotation": [0, 0, 0, 1]}, "width": 0.04}]"#).unwrap();
    let g = back.grasps[0];
    assert_eq!(g.centre(), Vec3::new(1.0, 2.0, 3.0));
    assert_eq!((g.width, g.depth, g.height, g.score, g.object_id), (0.04, 0.02, 0.02, 0.0, -1));
    assert!(read_grasps_json("[]").unwrap().grasps.is_empty());
}

fn parse_err(text: &str) -> String {
    match read_grasps_json(text) {
        Err(e @ Error::Parse { .. }) => e.to_string(),
        other => panic!("expected a parse error, got {other:?}"),
    }
}

#[test]
fn document_level_errors() {
    let body = r#""grasps": []"#;
    for (text, needle) in [
        ("", "EOF"),
        ("{", "EOF"),
        ("[1, 2", "EOF"),
        ("42", "found a number"),
        (r#""grasps""#, "found a string"),
        (&format!("{{{body}}}"), "no `format`"),
        (&format!(r#"{{"format": "graspnet", "version": 1, "frame": "object", {body}}}"#), r#"`format` is "graspnet""#),
        (&format!(r#"{{"format": 1, "version": 1, "frame": "object", {body}}}"#), "must be the string"),
        (&format!(r#"{{"format": "gtpfa.grasps", "frame": "object", {body}}}"#), "no `version`"),
        (&format!(r#"{{"format": "gtpfa.grasps", "version": 2, "frame": "object", {body}}}"#), "version 2 is newer"),
        (&format!(r#"{{"format": "gtpfa.grasps", "version": "1", "frame": "object", {body}}}"#), "`version` must be 1"),
        (&format!(r#"{{"format": "gtpfa.grasps", "version": 0, "frame": "object", {body}}}"#), "`version` must be 1"),
        (&format!(r#"{{"format": "gtpfa.grasps", "version": 1.0, "frame": "object", {body}}}"#), "`version` must be 1"),
        (&format!(r#"{{"format": "gtpfa.grasps", "version": 1, {body}}}"#), "no `frame`"),
        (&format!(r#"{{"format": "gtpfa.grasps", "version": 1, "frame": "camera", {body}}}"#), "`frame` must be"),
        (r#"{"format": "gtpfa.grasps", "version": 1, "frame": "world"}"#, "no `grasps`"),
        (r#"{"format": "gtpfa.grasps", "version": 1, "frame": "world", "grasps": {}}"#, "must be an array"),
        (
            &format!(r#"{{"format": "gtpfa.grasps", "version": 1, "frame": "world", "units": "m", {body}}}"#),
            "unknown top-level key `units`",
        ),
    ] {
        let msg = parse_err(text);
        assert!(msg.starts_with("JSON parse error"), "{msg}");
        assert!(msg.contains(needle), "`{msg}` should mention `{needle}` (input {text})");
    }
}

const OK: &str = r#"{"pose": {"rotation": [0, 0, 0, 1], "translation": [0, 0, 0]}, "width": 0.05}"#;

/// A document whose grasps are `OK, OK, bad` so the bad one is row 2.
fn third_is(bad: &str) -> String {
    format!(r#"{{"format": "gtpfa.grasps", "version": 1, "frame": "object", "grasps": [{OK}, {OK}, {bad}]}}"#)
}

fn assert_row_field(text: &str, row: usize, field: Option<&str>, needle: &str) {
    match read_grasps_json(text) {
        Err(Error::Invalid { location, message }) => {
            let want = match field {
                Some(f) => Location::field(row, f),
                None => Location::row(row),
            };
            assert_eq!(location, want, "message: {message}");
            assert!(message.contains(needle), "`{message}` should mention `{needle}`");
        }
        other => panic!("expected an error at row {row}, got {other:?}"),
    }
}

#[test]
fn grasp_errors_name_row_and_field() {
    let pose = r#""pose": {"rotation": [0, 0, 0, 1], "translation": [0, 0, 0]}"#;
    for (bad, field, needle) in [
        ("7".to_owned(), None, "must be an object"),
        (format!(r#"{{{pose}}}"#), Some("width"), "no `width`"),
        (r#"{"width": 0.05}"#.to_owned(), Some("pose"), "no `pose`"),
        (format!(r#"{{{pose}, "width": -0.01}}"#), Some("width"), "negative"),
        (format!(r#"{{{pose}, "width": "wide"}}"#), Some("width"), "must be a number"),
        (format!(r#"{{{pose}, "width": 1e39}}"#), Some("width"), "outside the float32 range"),
        (format!(r#"{{{pose}, "width": 0.05, "height": -1}}"#), Some("height"), "negative"),
        (format!(r#"{{{pose}, "width": 0.05, "score": null}}"#), Some("score"), "found null"),
        (format!(r#"{{{pose}, "width": 0.05, "dpeth": 0.01}}"#), Some("dpeth"), "unknown grasp field"),
        (format!(r#"{{{pose}, "width": 0.05, "object_id": 1.5}}"#), Some("object_id"), "32-bit integer"),
        (format!(r#"{{{pose}, "width": 0.05, "object_id": 3000000000}}"#), Some("object_id"), "32-bit integer"),
        (r#"{"pose": [0, 0, 0], "width": 0.05}"#.to_owned(), Some("pose"), "must be an object"),
        (r#"{"pose": {"translation": [0, 0, 0]}, "width": 0.05}"#.to_owned(), Some("rotation"), "no `rotation`"),
        (r#"{"pose": {"rotation": [0, 0, 0, 1]}, "width": 0.05}"#.to_owned(), Some("translation"), "no `translation`"),
        (
            r#"{"pose": {"rotation": [0, 0, 1], "translation": [0, 0, 0]}, "width": 0.05}"#.to_owned(),
            Some("rotation"),
            "4 numbers, found 3",
        ),
        (
            r#"{"pose": {"rotation": [0, 0, 0, 2], "translation": [0, 0, 0]}, "width": 0.05}"#.to_owned(),
            Some("rotation"),
            "unit quaternion",
        ),
        (
            r#"{"pose": {"rotation": [0, 0, 0, 0], "translation": [0, 0, 0]}, "width": 0.05}"#.to_owned(),
            Some("rotation"),
            "unit quaternion",
        ),
        (
            r#"{"pose": {"rotation": [0, 0, 0, 1], "translation": "origin"}, "width": 0.05}"#.to_owned(),
            Some("translation"),
            "array of 3 numbers",
        ),
        (
            r#"{"pose": {"rotation": [0, 0, 0, 1], "translation": [0, "y", 0]}, "width": 0.05}"#.to_owned(),
            Some("translation"),
            "found a string",
        ),
        (
            r#"{"pose": {"rotation": [0, 0, 0, 1], "translation": [0, 0, 1e300]}, "width": 0.05}"#.to_owned(),
            Some("translation"),
            "float32 range",
        ),
        (
            r#"{"pose": {"rotation": [0, 0, 0, 1], "translation": [0, 0, 0], "scale": 2}, "width": 0.05}"#.to_owned(),
            Some("pose"),
            "unknown pose field `scale`",
        ),
    ] {
        assert_row_field(&third_is(&bad), 2, field, needle);
        // The same in a bare array.
        assert_row_field(&format!("[{OK}, {OK}, {bad}]"), 2, field, needle);
    }
    let shown = read_grasps_json(&third_is(&format!(r#"{{{pose}, "width": -0.01}}"#))).unwrap_err();
    assert!(shown.to_string().starts_with("row 2, field `width`"), "{shown}");
}

#[test]
fn non_finite_values_do_not_read_back() {
    let mut g = Grasp::new(Pose::IDENTITY, 0.05);
    g.score = f32::NAN;
    let text = write_grasps_json(&[g], GraspFrame::Object);
    assert!(text.contains("\"score\":null"), "{text}");
    assert_row_field(&text, 0, Some("score"), "found null");
}
