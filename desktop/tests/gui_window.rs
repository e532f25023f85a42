//! `gtpfa gui` in a real window: an X server without a display (Xvfb, through `xvfb-run`),
//! winit and wgpu on Mesa's software Vulkan driver. The screenshot hook saves the window, which
//! must show the scene.
#![allow(clippy::unwrap_used)]

use std::path::Path;
use std::process::Command;

fn gtpfa() -> Command {
    Command::new(env!("CARGO_BIN_EXE_gtpfa"))
}

fn xvfb_run() -> Command {
    let ok = Command::new("xvfb-run").arg("--help").output().is_ok();
    assert!(ok, "the window tests need xvfb-run (Debian package xvfb; scripts/test.sh installs it)");
    let mut c = Command::new("xvfb-run");
    c.args(["-a", "-s", "-screen 0 1600x1000x24"]);
    c
}

/// RGBA pixels of a PNG.
fn decode(path: &Path) -> (u32, u32, Vec<[u8; 4]>) {
    let mut d = png::Decoder::new(std::io::Cursor::new(std::fs::read(path).unwrap()));
    d.set_transformations(png::Transformations::EXPAND);
    let mut r = d.read_info().unwrap();
    let mut buf = vec![0; r.output_buffer_size().unwrap()];
    let info = r.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgba);
    let px = buf[..info.buffer_size()].chunks(4).map(|c| [c[0], c[1], c[2], c[3]]).collect();
    (info.width, info.height, px)
}

#[test]
fn the_window_opens_and_its_screenshot_shows_the_scene() {
    let dir = tempfile::tempdir().unwrap();
    let shot = dir.path().join("shot.png");
    let out = xvfb_run()
        .arg(env!("CARGO_BIN_EXE_gtpfa"))
        .args(["gui", "--task", "pick-cube", "--size", "1280x800", "--exit-after-frames", "8", "--screenshot"])
        .arg(&shot)
        .arg("--records")
        .arg(dir.path().join("pick.jsonl"))
        .current_dir(dir.path())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "gtpfa gui failed ({}):\n{stderr}", out.status);
    assert!(stderr.contains("saved"), "{stderr}");
    let (w, h, px) = decode(&shot);
    assert_eq!((w, h), (1280, 800), "the screenshot is not the window's size");
    // The 3D view (the middle of the window) is not the panels' flat grey: the table, the cube
    // and the grippers cover it.
    let panel = px[(h as usize - 2) * w as usize + 2];
    let (x0, x1, y0, y1) = (w * 45 / 100, w * 70 / 100, h * 20 / 100, h * 55 / 100);
    let mut differing = 0;
    let mut total = 0;
    let mut table_like = 0;
    for y in y0..y1 {
        for x in x0..x1 {
            let p = px[(y * w + x) as usize];
            total += 1;
            let d: i32 = (0..3).map(|i| (i32::from(p[i]) - i32::from(panel[i])).abs()).sum();
            if d > 60 {
                differing += 1;
            }
            // The table is drawn in a warm grey (red > green > blue).
            if p[0] > p[1] && p[1] > p[2] && p[0] > 80 {
                table_like += 1;
            }
        }
    }
    assert!(differing * 2 > total, "the 3D view looks empty: {differing} of {total} pixels differ from the panel");
    assert!(table_like * 10 > total, "no table in the 3D view: {table_like} of {total} pixels");
}

#[test]
fn bad_arguments_fail_before_any_window() {
    let o = gtpfa().args(["gui", "--task", "no-such-task"]).output().unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no-such-task"));
    let o = gtpfa().args(["gui", "--size", "10x10"]).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("between 200 and 10000"));
    let dir = tempfile::tempdir().unwrap();
    let o = gtpfa().args(["gui", "--candidates"]).arg(dir.path().join("missing.npy")).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("missing.npy"));
}
