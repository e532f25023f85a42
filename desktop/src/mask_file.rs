//! Image-mask files for `gtpfa filter --mask`: a label PNG seen by a posed camera.
//!
//! ```json
//! { "format": "gtpfa.image-mask", "version": 1,
//!   "labels": "labels.png",
//!   "camera": { "fx": 600, "fy": 600, "cx": 320, "cy": 240, "width": 640, "height": 480 },
//!   "world_from_camera": { "translation": [0.4, 0, 0.6], "rotation": { "quat_xyzw": [1, 0, 0, 0] } },
//!   "roles": { "1": "preferred", "2": "forbidden", "3": "buffer" } }
//! ```
//!
//! `labels` is a grayscale PNG (8 or 16 bit) next to the JSON file whose pixel values are the
//! labels (Set-of-Mark segment ids); the camera follows OpenCV's convention (x right, y down,
//! z forward). Labels without a role are ignored.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{Context, Result};
use gtpfa::prior::{CameraIntrinsics, ImageMaskPrior, MaskRole};
use serde::Deserialize;

use crate::inputs::BadInput;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct MaskFile {
    format: String,
    version: u32,
    labels: String,
    camera: CameraIntrinsics,
    world_from_camera: gtpfa::object::PoseSpec,
    #[serde(default)]
    roles: BTreeMap<String, MaskRole>,
}

/// Reads a mask file and its label image.
pub fn read(path: &Path) -> Result<ImageMaskPrior> {
    let name = path.display();
    let text = crate::inputs::read_text(path, crate::inputs::Kind::Mask)?;
    let f: MaskFile = serde_json::from_str(&text).map_err(|e| BadInput(format!("{name}: bad mask file: {e}")))?;
    if f.format != "gtpfa.image-mask" || f.version != 1 {
        return Err(BadInput(format!(
            "{name}: expected format `gtpfa.image-mask` version 1, got `{}` {}",
            f.format, f.version
        ))
        .into());
    }
    let png_path = path.parent().unwrap_or(Path::new(".")).join(&f.labels);
    let (labels, size) = read_labels(&png_path)?;
    let mut roles = BTreeMap::new();
    for (k, v) in f.roles {
        let id: u32 = k.parse().map_err(|_| BadInput(format!("{name}: roles: label `{k}` is not a number")))?;
        roles.insert(id, v);
    }
    let pose = f
        .world_from_camera
        .to_pose(gtpfa::error::Location { row: None, field: Some("world_from_camera".into()) })
        .with_context(|| format!("{name}: bad camera pose"))?;
    ImageMaskPrior::new(f.camera, pose, labels, size, roles)
        .with_context(|| format!("{name}: mask does not fit the camera"))
}

fn read_labels(path: &Path) -> Result<(Vec<u32>, (u32, u32))> {
    let name = path.display();
    let bytes = crate::inputs::read(path, crate::inputs::Kind::LabelImage)?;
    let mut decoder = png::Decoder::new(std::io::Cursor::new(bytes));
    decoder.set_transformations(png::Transformations::IDENTITY);
    let mut reader = decoder.read_info().map_err(|e| BadInput(format!("{name}: not a PNG: {e}")))?;
    let mut buf = vec![0; reader.output_buffer_size().unwrap_or(0)];
    let info = reader.next_frame(&mut buf).map_err(|e| BadInput(format!("{name}: broken PNG: {e}")))?;
    let (w, h) = (info.width, info.height);
    let labels: Vec<u32> = match (info.color_type, info.bit_depth) {
        (png::ColorType::Grayscale, png::BitDepth::Eight) => {
            buf[..info.buffer_size()].iter().map(|&v| u32::from(v)).collect()
        }
        (png::ColorType::Grayscale, png::BitDepth::Sixteen) => {
            buf[..info.buffer_size()].chunks_exact(2).map(|c| u32::from(u16::from_be_bytes([c[0], c[1]]))).collect()
        }
        (ct, bd) => {
            return Err(
                BadInput(format!("{name}: label image must be 8- or 16-bit grayscale, got {ct:?} {bd:?}")).into()
            );
        }
    };
    Ok((labels, (w, h)))
}
