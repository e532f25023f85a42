// What the browser tests share: argument parsing, a check list, a headless Chromium page with
// its console captured, and the ending (console log written, non-zero exit on any failure).
import { chromium } from "playwright-core";
import { writeFileSync, mkdirSync } from "node:fs";
import { join } from "node:path";

/** Starts a test: `usage` names the arguments; returns what the test body needs. */
export async function start({ usage, extraArgs = [], viewport }) {
  const argv = process.argv.slice(2);
  const [url, candsPath, cliReportPath, lambdaText, outDir] = argv;
  if (!outDir) {
    console.error(`usage: ${usage}`);
    process.exit(2);
  }
  mkdirSync(outDir, { recursive: true });
  const failures = [];
  const check = (ok, what) => {
    console.log(`${ok ? "ok  " : "FAIL"} ${what}`);
    if (!ok) failures.push(what);
  };
  const browser = await chromium.launch({
    executablePath: process.env.CHROMIUM || "/usr/bin/chromium",
    args: ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
           "--disable-component-update", "--disable-sync", ...extraArgs],
  });
  const page = await browser.newPage({ viewport });
  const logs = [];
  page.on("console", (m) => logs.push(`[${m.type()}] ${m.text()}`));
  page.on("pageerror", (e) => logs.push(`[pageerror] ${e.message}`));
  return { argv, url, candsPath, cliReportPath, lambda: Number(lambdaText), outDir, failures, check, browser, page, logs };
}

/** Runs the test body, then writes the console log and exits 1 when any check failed. */
export async function run(t, logName, passed, body) {
  try {
    await body();
  } catch (e) {
    t.failures.push(String(e && e.stack ? e.stack : e));
    console.error(e);
  } finally {
    writeFileSync(join(t.outDir, logName), t.logs.join("\n"));
    await t.browser.close();
  }
  if (t.failures.length) {
    console.error(`\n${t.failures.length} check(s) failed; page console in ${join(t.outDir, logName)}`);
    console.error(t.logs.slice(-20).join("\n"));
    process.exit(1);
  }
  console.log(passed);
}
