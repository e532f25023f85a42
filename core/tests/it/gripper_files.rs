//! Gripper presets and custom gripper files.

#![allow(clippy::unwrap_used)]

use gtpfa::gripper::{Gripper, GripperBody, PRESETS};

#[test]
fn presets_round_trip_through_toml_and_json() {
    for name in PRESETS {
        let g = Gripper::preset(name).unwrap();
        let toml = toml::to_string(&g).unwrap();
        assert_eq!(Gripper::from_toml_str(&toml).unwrap(), g, "{name} via TOML");
        let json = serde_json::to_string(&g).unwrap();
        assert_eq!(Gripper::from_json_str(&json).unwrap(), g, "{name} via JSON");
    }
}

#[test]
fn unknown_preset_lists_the_known_ones() {
    let e = Gripper::preset("franka").unwrap_err().to_string();
    for name in PRESETS {
        assert!(e.contains(name), "{e}");
    }
}

#[test]
fn bad_custom_gripper_names_the_field() {
    let text = toml::to_string(&Gripper::panda()).unwrap().replace("thickness = 0.012", "thickness = -0.012");
    let e = Gripper::from_toml_str(&text).unwrap_err().to_string();
    assert!(e.contains("finger.thickness"), "{e}");
    let e = Gripper::from_toml_str("name = \"x\"\nmax_width = 0.1\n").unwrap_err().to_string();
    assert!(e.contains("missing field"), "{e}");
    let e = Gripper::from_toml_str(&format!("{}\nfingers = 2\n", toml::to_string(&Gripper::panda()).unwrap()))
        .unwrap_err()
        .to_string();
    assert!(e.contains("fingers"), "unknown keys are rejected: {e}");
}

#[test]
fn extra_boxes_sit_behind_the_palm() {
    let mut g = Gripper::panda();
    g.extras.push(gtpfa::gripper::ExtraBox {
        name: Some("camera".into()),
        centre: [0.0, 0.0, -0.02],
        half_extents: [0.03, 0.03, 0.02],
    });
    g.validate().unwrap();
    let boxes = g.boxes(0.05, 0.01);
    let palm = boxes.iter().find(|b| b.body == GripperBody::Palm).unwrap();
    let extra = boxes.iter().find(|b| b.body == GripperBody::Extra).unwrap();
    let palm_back = palm.pose.translation.z - palm.half_extents.z;
    assert!((extra.pose.translation.z - (palm_back - 0.02)).abs() < 1e-6);
}

#[test]
fn graspnet_palm_follows_the_opening() {
    let g = Gripper::graspnet();
    for w in [0.02, 0.06, 0.1] {
        let palm = g.boxes(w, 0.02).into_iter().find(|b| b.body == GripperBody::Palm).unwrap();
        assert!((palm.half_extents.y - (w / 2.0 + 0.01)).abs() < 1e-6);
        // GraspNet: bottom from depth − 0.06 − 0.01 to depth − 0.06.
        assert!((palm.pose.translation.z - (0.02 - 0.06 - 0.005)).abs() < 1e-6);
    }
}
