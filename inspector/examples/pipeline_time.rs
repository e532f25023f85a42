//! Native timing of the filtering pipeline (checks + prior + scoring) on a candidates file,
//! for the wasm/native ratio that `scripts/e2e.sh --bench` reports.
//!
//! `cargo run --release -p gtpfa-inspector --example pipeline_time -- TASK CANDS.npy`
//! prints the median of three runs in milliseconds.

use gtpfa_inspector::Session;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let [_, task, path] = args.as_slice() else {
        return Err("usage: pipeline_time TASK CANDS.npy".into());
    };
    let bytes = std::fs::read(path)?;
    let mut times = Vec::new();
    for _ in 0..3 {
        let mut s = Session::builtin(task)?;
        s.load_candidates(path, &bytes)?;
        let t0 = std::time::Instant::now();
        s.update();
        times.push(t0.elapsed().as_secs_f64() * 1e3);
    }
    times.sort_by(f64::total_cmp);
    println!("{:.1}", times[1]);
    Ok(())
}
