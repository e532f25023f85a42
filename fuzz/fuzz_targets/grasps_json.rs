//! `read_grasps_json` on arbitrary UTF-8: must return `Ok` or `Err`, never panic. Whatever it
//! accepts must survive a write/read round trip unchanged.
#![no_main]

use gtpfa::io::{GraspFrame, read_grasps_json, write_grasps_json};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(s) = std::str::from_utf8(data) else { return };
    if let Ok(list) = read_grasps_json(s) {
        let frame = list.frame.unwrap_or(GraspFrame::Object);
        let again = read_grasps_json(&write_grasps_json(&list.grasps, frame));
        assert!(again.is_ok_and(|l| l.grasps == list.grasps), "accepted grasps must round-trip");
    }
});
