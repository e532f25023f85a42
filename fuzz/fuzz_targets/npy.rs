//! `read_graspnet_npy` on arbitrary bytes: must return `Ok` or `Err`, never panic, hang or
//! allocate without bound. Whatever it accepts must survive a write/read round trip.
#![no_main]

use gtpfa::io::{read_graspnet_npy, write_graspnet_npy};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(grasps) = read_graspnet_npy(data) {
        let again = read_graspnet_npy(&write_graspnet_npy(&grasps));
        assert!(again.is_ok_and(|g| g.len() == grasps.len()), "accepted grasps must round-trip");
    }
});
