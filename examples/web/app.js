// The page's code: gtpfa's JavaScript API (class Pipeline) driven from plain DOM controls.
//
// Shows the whole JS API round trip without the inspector UI: `new Pipeline(task)`, `sample` or
// `loadCandidates` (a GraspNet .npy or JSON file), `setWeights(λ, β)`, `run()` for the counts
// and the ranking, `candidates()` for every candidate's score terms. See index.html for how to
// serve it; tests/e2e/example_web.mjs checks it against `gtpfa filter` in headless Chromium.
//
// For scripts and tests the page publishes `window.example = { ready, pipeline, summary }` and
// counts its renders in `document.body.dataset.runs` (failed inputs in `dataset.errors`).
import init, { Pipeline } from "./pkg/gtpfa_wasm.js";

const $ = (id) => document.getElementById(id);
const params = new URLSearchParams(location.search);
const top = Number(params.get("top") || 10);
let pipeline = null;
let source = "";

function say(text, isError = false) {
  $("message").textContent = text;
  $("message").className = isError ? "" : "info";
  if (isError) document.body.dataset.errors = String(Number(document.body.dataset.errors || 0) + 1);
}

const fmt = (x) => (typeof x === "number" ? x.toFixed(3) : String(x));

function cell(row, text, cls) {
  const td = row.insertCell();
  td.textContent = text;
  if (cls) td.className = cls;
}

// Runs what is stale and shows the counts and the top of the ranking.
function render() {
  const summary = pipeline.run();
  const terms = pipeline.candidates(); // one entry per candidate, in candidate order
  for (const td of document.querySelectorAll("[data-count]")) {
    td.textContent = String(summary.counts[td.dataset.count]);
  }
  $("selected").textContent = summary.selected === null || summary.selected === undefined ? "none" : String(summary.selected);
  $("source").textContent = `${source} on ${summary.scene}, gripper ${summary.gripper}, λ = ${summary.weights.lambda}, β = ${summary.weights.beta}`;
  const body = $("ranking").tBodies[0];
  body.replaceChildren();
  summary.ranked.slice(0, top).forEach((index, rank) => {
    const c = terms[index];
    const row = body.insertRow();
    row.dataset.index = String(c.index);
    cell(row, String(rank + 1));
    cell(row, String(c.index));
    for (const x of [c.s_base, c.s_prior, c.risk, c.score]) cell(row, fmt(x));
    cell(row, c.verdict, "text");
    cell(row, c.reason, "text");
  });
  say(summary.warnings.length ? `prior warnings: ${summary.warnings.join("; ")}` : "");
  window.example = { ready: true, pipeline, summary };
  document.body.dataset.runs = String(Number(document.body.dataset.runs || 0) + 1);
}

function setWeights() {
  pipeline.setWeights(Number($("lambda").value), Number($("beta").value)); // throws on NaN
}

// Every control change re-runs; an error (a bad file, a bad number) is shown and the page
// keeps what it had.
function guarded(f) {
  return async (...args) => {
    try {
      await f(...args);
    } catch (e) {
      say(e && e.message ? e.message : String(e), true);
    }
  };
}

function sample() {
  const n = Number($("n").value), seed = Number($("seed").value);
  pipeline.sample(n, seed);
  source = `${n} sampled (seed ${seed})`;
  render();
}

async function main() {
  await init();
  for (const name of Pipeline.tasks()) $("task").add(new Option(name, name));
  $("task").value = params.get("task") || "pull-cube-tool";
  for (const id of ["n", "seed", "lambda", "beta"]) if (params.has(id)) $(id).value = params.get(id);
  pipeline = new Pipeline($("task").value);
  setWeights();

  $("task").addEventListener("change", guarded(() => { pipeline.loadTask($("task").value); setWeights(); sample(); }));
  $("sample").addEventListener("click", guarded(sample));
  for (const id of ["lambda", "beta"]) $(id).addEventListener("change", guarded(() => { setWeights(); render(); }));
  $("candidates").addEventListener("change", guarded(async (ev) => {
    const file = ev.target.files[0];
    ev.target.value = "";
    if (!file) return;
    const n = pipeline.loadCandidates(file.name, new Uint8Array(await file.arrayBuffer())); // throws on a bad file
    source = `${n} from ${file.name}`;
    render();
  }));
  $("controls").disabled = false;
  sample();
}

main().catch((e) => {
  say(`could not start: ${e && e.message ? e.message : e}`, true);
  window.example = { error: String(e && e.message ? e.message : e) };
});
