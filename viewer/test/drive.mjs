// Drives the viewer page in headless Chromium (Debian's, through playwright-core) for the browser
// tests: serves a folder with `python3 -m http.server` (what users run), opens pages, clicks, and
// saves screenshots and a report. The checks on the pictures are the caller's (a GoogleTest).
//
//   node drive.mjs SPEC.json OUT_DIR
// SPEC: {"chromium": path, "viewport": [w, h], "canvas": css (default #view),
//        "pages": [{"name", "root", "path",
//        "actions": [{"shot": name} | {"select": [css, value]} | {"click": css} |
//                    {"check": [css, bool]} | {"drag": [dx, dy]}]}]}
// A drag presses the left button at the canvas centre and moves by (dx, dy) pixels (an orbit).
// A "shot" waits until the page says ready (or error), then saves NAME.png, the canvas's centred
// square (the size of the canvas height), and NAME_page.png, the whole page.
// Exit codes: 0 report written, 77 the browser cannot start (the reason on stderr), 1 otherwise.
import { spawn } from 'node:child_process';
import fs from 'node:fs';
import path from 'node:path';

const SKIP = 77;
const [specPath, outDir] = process.argv.slice(2);
if (!specPath || !outDir) {
  console.error('usage: node drive.mjs SPEC.json OUT_DIR');
  process.exit(1);
}
const spec = JSON.parse(fs.readFileSync(specPath, 'utf8'));
fs.mkdirSync(outDir, { recursive: true });

// python3 -m http.server on a free loopback port; resolves with {port, stop}.
function serve(root) {
  return new Promise((resolve, reject) => {
    const child = spawn('python3', ['-u', '-m', 'http.server', '0', '--bind', '127.0.0.1'],
      { cwd: root, stdio: ['ignore', 'pipe', 'pipe'] });
    let text = '';
    const timer = setTimeout(() => reject(new Error(`http.server did not start: ${text}`)), 10000);
    child.on('error', (e) => reject(new Error(`cannot run python3 -m http.server: ${e.message}`)));
    child.stdout.on('data', (d) => {
      text += d;
      const m = /port (\d+)/.exec(text);
      if (m) {
        clearTimeout(timer);
        resolve({ port: Number(m[1]), stop: () => child.kill() });
      }
    });
    child.stderr.on('data', () => {});  // the access log
  });
}

async function waitSettled(page, timeoutMs) {
  await page.waitForFunction(
    () => ['ready', 'error'].includes(document.body.dataset.state), null, { timeout: timeoutMs });
}

async function shot(page, name, outDir) {
  await waitSettled(page, spec.timeout_ms || 60000);
  const box = await page.locator(spec.canvas || '#view').boundingBox();
  const side = Math.round(box.height);
  const clip = { x: Math.round(box.x + (box.width - side) / 2), y: Math.round(box.y),
    width: side, height: side };
  await page.screenshot({ path: path.join(outDir, `${name}.png`), clip });
  await page.screenshot({ path: path.join(outDir, `${name}_page.png`) });
  return page.evaluate(() => ({
    state: document.body.dataset.state,
    count_text: document.getElementById('count').textContent,
    error_visible: !document.getElementById('error').hidden &&
      document.getElementById('error').getBoundingClientRect().height > 0,
    error_text: document.getElementById('error').textContent,
    first_frame_ms: window.ghViewer ? window.ghViewer.firstFrameMs : null,
    shown: window.ghViewer ? window.ghViewer.shown : null,
    title: document.title,
  }));
}

async function runPage(browser, p, report) {
  const server = await serve(p.root);
  const origin = `http://127.0.0.1:${server.port}`;
  const context = await browser.newContext({ viewport: { width: spec.viewport[0],
    height: spec.viewport[1] }, deviceScaleFactor: 1 });
  const result = { name: p.name, console_errors: [], external_requests: [], failed_requests: [],
    shots: {} };
  // Nothing but the local server may be reached: the page must work without a network.
  await context.route('**/*', (route) => {
    if (route.request().url().startsWith(origin)) return route.continue();
    result.external_requests.push(route.request().url());
    return route.abort();
  });
  const page = await context.newPage();
  page.on('console', (m) => {
    if (m.type() === 'error') result.console_errors.push(m.text());
  });
  page.on('pageerror', (e) => result.console_errors.push(`pageerror: ${e.message}`));
  page.on('requestfailed', (r) => result.failed_requests.push(r.url()));
  const t0 = Date.now();
  try {
    await page.goto(`${origin}/${p.path}`);
    for (const a of p.actions) {
      if (a.shot) {
        result.shots[a.shot] = await shot(page, a.shot, outDir);
        if (result.load_ms === undefined) result.load_ms = Date.now() - t0;
      } else if (a.select) {
        await page.selectOption(a.select[0], a.select[1]);
      } else if (a.click) {
        await page.click(a.click);
      } else if (a.check) {
        await page.setChecked(a.check[0], a.check[1]);
      } else if (a.drag) {
        const box = await page.locator(spec.canvas || '#view').boundingBox();
        const [x, y] = [box.x + box.width / 2, box.y + box.height / 2];
        await page.mouse.move(x, y);
        await page.mouse.down();
        await page.mouse.move(x + a.drag[0], y + a.drag[1], { steps: 4 });
        await page.mouse.up();
      }
    }
  } catch (e) {
    result.failure = String(e.message || e);
  } finally {
    await context.close();
    server.stop();
  }
  report.pages.push(result);
}

async function main() {
  let chromium;
  try {
    ({ chromium } = await import('playwright-core'));
  } catch (e) {
    console.error(`SKIP: playwright-core is not installed (npm ci in viewer/): ${e.message}`);
    return SKIP;
  }
  const executablePath = spec.chromium;
  if (!executablePath || !fs.existsSync(executablePath)) {
    console.error(`SKIP: no Chromium at ${executablePath} (scripts/install-deps.sh installs it)`);
    return SKIP;
  }
  let browser;
  try {
    // Software WebGL 2 (SwiftShader): the machines have no GPU.
    browser = await chromium.launch({ executablePath, headless: true,
      args: ['--use-angle=swiftshader', '--enable-unsafe-swiftshader', '--ignore-gpu-blocklist',
        '--no-sandbox'] });
  } catch (e) {
    console.error(`SKIP: Chromium at ${executablePath} does not start: ${e.message}`);
    return SKIP;
  }
  const report = { browser: browser.version(), pages: [] };
  try {
    for (const p of spec.pages) await runPage(browser, p, report);
  } finally {
    await browser.close();
  }
  fs.writeFileSync(path.join(outDir, 'report.json'), JSON.stringify(report, null, 1));
  return 0;
}

main().then((code) => process.exit(code), (e) => {
  console.error(e.stack || String(e));
  process.exit(1);
});
