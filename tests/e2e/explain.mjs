// End-to-end test of the grounding explanation in headless Chromium (Debian's /usr/bin/chromium).
//
//   node tests/e2e/explain.mjs URL CANDS.npy CLI_REPORT.json LAMBDA OUT_DIR
//
// OUT_DIR holds what `gtpfa filter --explain` printed under its `grounding:` heading for the
// built-in prior of pull-cube-tool (cli-explain-builtin.txt) and for the prior reply
// tests/e2e/fixtures/pull-cube-tool-reply.txt (cli-explain-reply.txt, with its stderr in
// cli-explain-reply.err: the `warning: …` lines; the reply has words that ground to nothing, so
// there is at least one). Checks that the page's prior panel
// (`handle.explain()`, the lines the panel shows) and the JavaScript API (`Pipeline.explain()`,
// `Pipeline.warnings()`) give exactly those lines and warnings for the same inputs, and that the
// "show regions" toggle is reachable.
import { start, run } from "./harness.mjs";
import { readFileSync } from "node:fs";
import { join } from "node:path";

const t = await start({ usage: "node explain.mjs URL CANDS.npy CLI_REPORT.json LAMBDA OUT_DIR", extraArgs: ["--use-angle=swiftshader", "--enable-unsafe-swiftshader"], viewport: { width: 1280, height: 800 } });
const { url, outDir, check, page } = t;
const replyPath = "tests/e2e/fixtures/pull-cube-tool-reply.txt";
const show = (s) => JSON.stringify(s);

await run(t, "explain-console.log", "explain: all checks passed", async () => {
  const cliBuiltin = readFileSync(join(outDir, "cli-explain-builtin.txt"), "utf8");
  const cliReply = readFileSync(join(outDir, "cli-explain-reply.txt"), "utf8");
  const cliWarnings = readFileSync(join(outDir, "cli-explain-reply.err"), "utf8").split("\n")
    .filter((l) => l.startsWith("warning: ")).map((l) => l.slice("warning: ".length));
  const reply = readFileSync(replyPath, "utf8");
  check(/^forbidden: .*part `hook`/m.test(cliBuiltin), `the CLI's built-in forbidden line names the hook: ${show(cliBuiltin)}`);
  check(cliReply.split("\n").filter(Boolean).length === 4, `the CLI printed a line per field for the reply: ${show(cliReply)}`);
  check(cliWarnings.some((w) => w.includes("flux capacitor")), `the CLI warns about the words that ground to nothing: ${show(cliWarnings)}`);

  await page.goto(url);
  await page.waitForFunction(() => window.gtpfa && (window.gtpfa.ready || window.gtpfa.error), null, { timeout: 60000 });
  const startError = await page.evaluate(() => window.gtpfa.error || null);
  if (startError) throw new Error(`the page did not start: ${startError}`);

  // The page's prior panel: built-in task, then the reply dropped on the page.
  const panel = await page.evaluate(async (reply) => {
    const frame = () => new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r)));
    const h = window.gtpfa.handle;
    h.loadTask("pull-cube-tool");
    await frame();
    const builtin = h.explain();
    const kind = h.openFile("pull-cube-tool-reply.txt", new TextEncoder().encode(reply));
    await frame();
    const regionsOn = h.showRegions(null);
    const regionsOff = h.showRegions(false);
    h.showRegions(true);
    await frame();
    return { builtin, kind, explained: h.explain(), warnings: h.warnings(), regionsOn, regionsOff,
             messages: h.messages() };
  }, reply);
  check(panel.builtin === cliBuiltin, `page (built-in prior) explains as the CLI: ${show(panel.builtin)} vs ${show(cliBuiltin)}`);
  check(panel.kind === "prior", `the reply opened as a prior (${panel.kind})`);
  check(panel.explained === cliReply, `page (reply) explains as the CLI: ${show(panel.explained)} vs ${show(cliReply)}`);
  check(show(panel.warnings) === show(cliWarnings), `page warnings ${show(panel.warnings)} = CLI ${show(cliWarnings)}`);
  check(panel.regionsOn === true && panel.regionsOff === false, "the \"show regions\" toggle starts on and turns off");

  // The JavaScript API on the same inputs.
  const api = await page.evaluate((reply) => {
    const p = new window.gtpfa.Pipeline("pull-cube-tool");
    const builtin = p.explain();
    p.loadPrior("pull-cube-tool-reply.txt", reply);
    const out = { builtin, explained: p.explain(), warnings: p.warnings(), grounding: p.grounding() };
    p.free();
    return out;
  }, reply);
  check(api.builtin === cliBuiltin, `Pipeline.explain() (built-in prior) = CLI: ${show(api.builtin)}`);
  check(api.explained === cliReply, `Pipeline.explain() (reply) = CLI: ${show(api.explained)}`);
  check(show(api.warnings) === show(cliWarnings), `Pipeline.warnings() ${show(api.warnings)} = CLI ${show(cliWarnings)}`);
  check(Array.isArray(api.grounding) && show(api.grounding.map((f) => f.field)) === show(["preferred", "forbidden", "buffer", "rules"]),
        `Pipeline.grounding() has a member per field: ${show(api.grounding && api.grounding.map((f) => f.field))}`);
});
