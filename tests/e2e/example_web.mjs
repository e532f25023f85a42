// End-to-end test of the embedding example page examples/web/ (the JavaScript API in a plain
// page, no inspector UI) in headless Chromium (Debian's /usr/bin/chromium).
//
//   node tests/e2e/example_web.mjs URL CANDS.npy CLI_REPORT.json LAMBDA OUT_DIR
//
// URL serves the page at URL/examples/web/ with the wasm build beside it (scripts/e2e.sh sets
// that up). Checks, reading the page's tables:
// - sampled candidates: the page's counts and top ranking equal those of the JavaScript API
//   run on the same task, sample and weights;
// - CANDS.npy opened through the page's file input at λ = LAMBDA: counts, g* and the top
//   ranking (indices and S) equal `gtpfa filter`'s (CLI_REPORT.json, --report at the same λ);
// - a bad file shows a message naming it and leaves the tables as they were.
import { start, run } from "./harness.mjs";
import { readFileSync, writeFileSync } from "node:fs";
import { join } from "node:path";

const t = await start({ usage: "node example_web.mjs URL CANDS.npy CLI_REPORT.json LAMBDA OUT_DIR", extraArgs: [], viewport: { width: 1100, height: 900 } });
const { url, candsPath, cliReportPath, lambda, outDir, check, page, logs } = t;
const BUCKETS = ["total", "geometry_fail", "keep", "buffer", "drop"];
const same = (a, b) => JSON.stringify(a) === JSON.stringify(b);

// What the page shows: counts, g*, the ranking rows, the message.
const tables = () => page.evaluate(() => {
  const counts = {};
  for (const td of document.querySelectorAll("[data-count]")) counts[td.dataset.count] = Number(td.textContent);
  const rows = [...document.querySelectorAll("#ranking tbody tr")].map((tr) => {
    const c = [...tr.cells].map((td) => td.textContent);
    return { index: Number(c[1]), score: c[5], verdict: c[6] };
  });
  return { counts, selected: document.getElementById("selected").textContent, rows,
           message: document.getElementById("message").textContent,
           runs: Number(document.body.dataset.runs || 0), errors: Number(document.body.dataset.errors || 0) };
});
const waitFor = (key, above) => page.waitForFunction(
  ([key, above]) => Number(document.body.dataset[key] || 0) > above, [key, above], { timeout: 60000 });

await run(t, "example-web-console.log", "example page: all checks passed", async () => {
  const n = 1000, seed = 5;
  await page.goto(`${url}examples/web/?task=pull-cube-tool&n=${n}&seed=${seed}&lambda=${lambda}&beta=1`);
  await page.waitForFunction(() => window.example && (window.example.ready || window.example.error), null, { timeout: 60000 });
  const startError = await page.evaluate(() => window.example.error || null);
  if (startError) throw new Error(`the page did not start: ${startError}`);

  // 1. Sampled candidates: the page against the JavaScript API on its own.
  const sampled = await tables();
  const api = await page.evaluate(async ({ n, seed, lambda }) => {
    // The module the page imported and initialised (same URL, so the same instance).
    const { Pipeline } = await import(new URL("./pkg/gtpfa_wasm.js", location.href).href);
    const p = new Pipeline("pull-cube-tool");
    p.sample(n, seed);
    p.setWeights(lambda, 1.0);
    const r = p.run();
    const terms = p.candidates();
    p.free();
    return { counts: r.counts, selected: r.selected, top: r.ranked.slice(0, 10).map((i) => terms[i].score.toFixed(3)), ranked: r.ranked.slice(0, 10) };
  }, { n, seed, lambda });
  check(sampled.counts.total === n, `page samples ${sampled.counts.total} candidates (asked ${n})`);
  for (const k of BUCKETS) check(sampled.counts[k] === api.counts[k], `sampled: page ${k} = ${sampled.counts[k]}, Pipeline ${api.counts[k]}`);
  check(sampled.selected === String(api.selected), `sampled: page g* = ${sampled.selected}, Pipeline ${api.selected}`);
  check(same(sampled.rows.map((r) => r.index), api.ranked), `sampled: page top ${sampled.rows.length} = Pipeline's ranking`);
  check(same(sampled.rows.map((r) => r.score), api.top), "sampled: page S column = Pipeline's scores");

  // 2. The .npy through the file input: the page against `gtpfa filter`.
  const cli = JSON.parse(readFileSync(cliReportPath, "utf8"));
  const cliCounts = { keep: 0, buffer: 0, drop: 0, geometry_fail: 0, ...cli.counts, total: cli.candidates.length };
  const cliTop = cli.candidates.filter((c) => c.verdict === "keep" || c.verdict === "buffer")
    .sort((a, b) => b.score - a.score || a.index - b.index).slice(0, 10);
  let runs = (await tables()).runs;
  await page.setInputFiles("#candidates", candsPath);
  await waitFor("runs", runs);
  const fromFile = await tables();
  for (const k of BUCKETS) check(fromFile.counts[k] === cliCounts[k], `file: page ${k} = ${fromFile.counts[k]}, CLI ${cliCounts[k]}`);
  check(fromFile.selected === String(cli.selected), `file: page g* = ${fromFile.selected}, CLI ${cli.selected}`);
  check(same(fromFile.rows.map((r) => r.index), cliTop.map((c) => c.index)),
        `file: page top ${fromFile.rows.length} = CLI ranking (${cliTop.map((c) => c.index).join(" ")})`);
  check(same(fromFile.rows.map((r) => r.score), cliTop.map((c) => c.score.toFixed(3))), "file: page S column = CLI scores");
  check(fromFile.rows.every((r) => r.verdict === "keep" || r.verdict === "buffer"), "file: only kept or buffered candidates rank");

  // 3. A bad file: a message naming it, the tables unchanged.
  const errors = fromFile.errors;
  await page.setInputFiles("#candidates", { name: "broken.npy", mimeType: "application/octet-stream", buffer: Buffer.from("hello") });
  await waitFor("errors", errors);
  const afterBad = await tables();
  check(/broken\.npy: bad GraspNet \.npy/.test(afterBad.message), `bad file: the page says "${afterBad.message}"`);
  check(same(afterBad.counts, fromFile.counts) && same(afterBad.rows, fromFile.rows), "bad file: the tables are as they were");

  await page.screenshot({ path: join(outDir, "example-web.png"), fullPage: true });
});
