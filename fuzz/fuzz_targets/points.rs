//! The point-cloud readers (`.npy` and PCD) and the Contact-GraspNet `.npz` reader (zip,
//! deflate, numpy's pickles) on arbitrary bytes: `Ok` or `Err`, never a panic, a hang or an
//! unbounded allocation. The first byte picks the reader.
#![no_main]

use gtpfa::io::contact_graspnet::read_contact_graspnet_npz;
use gtpfa::io::points::{PointFormat, read_points};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&pick, rest)) = data.split_first() else { return };
    match pick % 3 {
        0 => {
            if let Ok(r) = read_points(rest, PointFormat::Npy) {
                assert_eq!(r.points.len() + r.dropped, r.total);
            }
        }
        1 => {
            if let Ok(r) = read_points(rest, PointFormat::Pcd) {
                assert!(r.points.iter().all(|p| p.is_finite()));
            }
        }
        _ => {
            let _ = read_contact_graspnet_npz(rest);
            let _ = gtpfa::io::pickle::unpickle(rest);
        }
    }
});
