// End-to-end test of the inspector page in headless Chromium (Debian's /usr/bin/chromium).
//
//   node tests/e2e/inspector.mjs URL CANDS.npy CLI_REPORT.json LAMBDA OUT_DIR [BENCH.npy]
//
// Loads the page, a built-in task and a GraspNet .npy, moves λ, and checks through the
// JavaScript API that the kept/buffer/dropped counts and g* equal those of `gtpfa filter`
// (CLI_REPORT.json, written with --report at the same λ). Checks that a bad file shows a
// message and changes nothing. Saves a screenshot and checks it has green (kept) and red
// (dropped) gripper pixels. With BENCH.npy (10k candidates) it also measures the frame time of
// re-score + redraw after a λ change (the default top 200 drawn, then all 10k through
// `setMaxShown`), the wasm time of the whole filtering pipeline and the page's load time, and
// writes them to OUT_DIR/bench.json.
import { start, run } from "./harness.mjs";
import { readFileSync, writeFileSync } from "node:fs";
import { basename, join } from "node:path";

const t = await start({ usage: "node inspector.mjs URL CANDS.npy CLI_REPORT.json LAMBDA OUT_DIR [BENCH.npy]", extraArgs: ["--use-angle=swiftshader", "--enable-unsafe-swiftshader"], viewport: { width: 1280, height: 800 } });
const { url, candsPath, cliReportPath, lambda, outDir, check, page, logs } = t;
const benchPath = t.argv[5];

await run(t, "console.log", "e2e: all checks passed", async () => {
  await page.goto(url);
  await page.waitForFunction(() => window.gtpfa && (window.gtpfa.ready || window.gtpfa.error), null, { timeout: 60000 });
  const startError = await page.evaluate(() => window.gtpfa.error || null);
  if (startError) throw new Error(`the page did not start: ${startError}`);
  // The page's load time (a first, cold load): from navigation to the wasm instantiated, to the
  // JavaScript API ready (the inspector started) and to the inspector's first frame painted.
  const load = await page.evaluate(async () => {
    await new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r)));
    const firstFrame = performance.now();
    const wasm = performance.getEntriesByType("resource").find((e) => e.name.endsWith(".wasm"));
    return { ...window.gtpfa.loadMs, first_frame_ms: firstFrame, frame_ms: window.gtpfa.handle.timing().frame_ms,
             wasm_fetched_ms: wasm ? wasm.responseEnd : null, wasm_bytes: wasm ? wasm.encodedBodySize : null };
  });
  console.log(`load: ${JSON.stringify(load)}`);
  check(load.frame_ms > 0, `the inspector drew its first frame ${load.first_frame_ms.toFixed(0)} ms after navigation`);

  const cli = JSON.parse(readFileSync(cliReportPath, "utf8"));
  const cliCounts = { keep: 0, buffer: 0, drop: 0, geometry_fail: 0, ...cli.counts };
  const cands = [...readFileSync(candsPath)];
  const name = basename(candsPath);

  // The page: built-in task, the .npy, λ moved as the slider would.
  const page_ = await page.evaluate(async ({ name, cands, lambda }) => {
    const h = window.gtpfa.handle;
    h.loadTask("pull-cube-tool");
    h.openFile(name, new Uint8Array(cands));
    h.setWeights(lambda, 1.0);
    await new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r)));
    return h.summary();
  }, { name, cands, lambda });
  for (const k of ["keep", "buffer", "drop", "geometry_fail"]) {
    check(page_.counts[k] === cliCounts[k], `page ${k} = ${page_.counts[k]}, CLI ${cliCounts[k]}`);
  }
  check(page_.selected === cli.selected, `page g* = ${page_.selected}, CLI ${cli.selected}`);
  check(page_.weights.lambda === lambda, `page λ = ${page_.weights.lambda}`);

  // The standalone JavaScript API on the same input.
  const api = await page.evaluate(({ name, cands, lambda }) => {
    const p = new window.gtpfa.Pipeline("pull-cube-tool");
    p.loadCandidates(name, new Uint8Array(cands));
    p.setWeights(lambda, 1.0);
    const r = p.run();
    const kept = p.keptNpy(false).length;
    let error = null;
    try { p.loadCandidates("broken.npy", new Uint8Array([1, 2, 3])); } catch (e) { error = e.message; }
    let weightsError = null;
    try { p.setWeights(NaN, 1); } catch (e) { weightsError = e.message; }
    return { r, kept, error, weightsError, after: p.run().counts };
  }, { name, cands, lambda });
  for (const k of ["keep", "buffer", "drop", "geometry_fail"]) {
    check(api.r.counts[k] === cliCounts[k], `Pipeline ${k} = ${api.r.counts[k]}, CLI ${cliCounts[k]}`);
  }
  check(api.r.selected === cli.selected, `Pipeline g* = ${api.r.selected}, CLI ${cli.selected}`);
  check(api.kept > 128, `keptNpy returned ${api.kept} bytes`);
  check(/broken\.npy: bad GraspNet \.npy/.test(api.error || ""), `bad .npy throws a readable error: ${api.error}`);
  check(/finite/.test(api.weightsError || ""), `NaN λ throws: ${api.weightsError}`);
  check(JSON.stringify(api.after) === JSON.stringify(api.r.counts), "a bad file leaves the pipeline's results as they were");

  // A bad file dropped on the page: a visible message, the page keeps its candidates.
  const bad = await page.evaluate(async () => {
    const h = window.gtpfa.handle;
    let thrown = null;
    try { h.openFile("not-really.npy", new TextEncoder().encode("hello")); } catch (e) { thrown = e.message; }
    await new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r)));
    return { thrown, messages: h.messages(), counts: h.summary().counts };
  });
  check(bad.messages.some((m) => m.level === "error" && m.text.includes("not-really.npy")), `the page shows: ${JSON.stringify(bad.messages.at(-1))}`);
  check(bad.counts.total === page_.counts.total, "the page kept its candidates after a bad file");

  // Screenshot: green (kept) and red (dropped) gripper pixels in the 3D view.
  await page.evaluate(() => new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r))));
  const shot = await page.screenshot({ path: join(outDir, "inspector.png") });
  const pixels = await page.evaluate(async (b64) => {
    const img = new Image();
    img.src = "data:image/png;base64," + b64;
    await img.decode();
    const c = document.createElement("canvas");
    c.width = img.width; c.height = img.height;
    const ctx = c.getContext("2d");
    ctx.drawImage(img, 0, 0);
    const d = ctx.getImageData(0, 0, c.width, c.height).data;
    let green = 0, red = 0, distinct = new Set();
    for (let i = 0; i < d.length; i += 4) {
      const [r, g, b] = [d[i], d[i + 1], d[i + 2]];
      if (g > 90 && g > 1.6 * r && g > 1.6 * b) green++;
      if (r > 90 && r > 2.2 * g && r > 2.2 * b) red++;
      if (i % 64 === 0) distinct.add((r >> 4) << 8 | (g >> 4) << 4 | (b >> 4));
    }
    return { green, red, distinct: distinct.size };
  }, shot.toString("base64"));
  check(pixels.distinct > 20, `screenshot is not blank (${pixels.distinct} distinct colours)`);
  check(pixels.green > 200, `green (kept) pixels: ${pixels.green}`);
  check(pixels.red > 200, `red (dropped) pixels: ${pixels.red}`);

  if (benchPath) {
    const big = [...readFileSync(benchPath)];
    const bench = await page.evaluate(async ({ big, name }) => {
      const frame = () => new Promise((r) => requestAnimationFrame(r));
      const h = window.gtpfa.handle;
      h.openFile(name, new Uint8Array(big));
      h.setWeights(1.0, 1.0);
      await frame(); await frame(); await frame();
      const n = h.summary().counts.total;
      // Slider moves: each frame after a λ change re-scores and rewrites the 10k grippers'
      // colours (the line instances stay; the view draws the top `max_shown`, 200 by default;
      // then all 10k, the worst case).
      const median = (v) => [...v].sort((a, b) => a - b)[Math.floor(v.length / 2)];
      const slider = async () => {
        const wall = [], ui = [];
        for (let k = 0; k < 30; k++) {
          h.setWeights(0.5 + 0.1 * k, 1.0);
          const t0 = performance.now();
          await frame();            // the frame that re-scores and redraws
          await frame();            // … and the next one starts once it was presented
          wall.push(performance.now() - t0);
          ui.push(h.timing().frame_ms);
        }
        return { ui, wall };
      };
      // The same two frames with nothing changed (a repaint asked for through the handle): what
      // the renderer alone costs per frame, for comparison.
      const idle = [];
      for (let k = 0; k < 30; k++) {
        h.showRegions();
        const t0 = performance.now();
        await frame(); await frame();
        idle.push(performance.now() - t0);
      }
      const shownDefault = await slider();
      const shownByDefault = h.setMaxShown(n);
      await frame(); await frame(); await frame();
      const shownAll = await slider();
      h.setMaxShown(shownByDefault);
      await frame();
      // The filtering pipeline alone (checks + prior + scoring) through the JavaScript API.
      const runs = [];
      for (let k = 0; k < 3; k++) {
        const p = new window.gtpfa.Pipeline("pull-cube-tool");
        p.loadCandidates(name, new Uint8Array(big));
        const t0 = performance.now();
        p.run();
        runs.push(performance.now() - t0);
        p.free();
      }
      return { candidates: n, shown_default: shownByDefault,
               frame_ui_ms_median: median(shownDefault.ui), two_frames_wall_ms_median: median(shownDefault.wall),
               idle_two_frames_wall_ms_median: median(idle),
               shown_all: n, frame_ui_ms_median_all: median(shownAll.ui), two_frames_wall_ms_median_all: median(shownAll.wall),
               pipeline_wasm_ms_median: median(runs), pipeline_wasm_ms: runs };
    }, { big, name: basename(benchPath) });
    bench.load = load;
    console.log(`bench: ${JSON.stringify(bench)}`);
    writeFileSync(join(outDir, "bench.json"), JSON.stringify(bench, null, 2));
  }
});
