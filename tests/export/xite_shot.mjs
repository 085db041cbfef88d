// Serves ROOT over http on a free port (X_ITE fetches the scene, which file:// pages may not),
// opens ROOT/PAGE in headless Chromium (playwright-core driving Debian's
// chromium-headless-shell), waits until the page sets window.xiteReady, writes a screenshot.
import { createServer } from 'node:http';
import { readFile } from 'node:fs/promises';
import { extname, join, normalize } from 'node:path';
import { chromium } from 'playwright-core';

const [root, pagePath, out] = process.argv.slice(2);
const types = { '.html': 'text/html', '.js': 'text/javascript', '.mjs': 'text/javascript', '.css': 'text/css',
                '.png': 'image/png', '.wrl': 'model/vrml', '.wasm': 'application/wasm', '.svg': 'image/svg+xml',
                '.woff2': 'font/woff2' };
const server = createServer(async (req, res) => {
  const file = normalize(join(root, decodeURIComponent(new URL(req.url, 'http://x').pathname)));
  if (!file.startsWith(normalize(root))) { res.writeHead(403); res.end(); return; }
  try {
    const data = await readFile(file);
    res.writeHead(200, { 'Content-Type': types[extname(file)] || 'application/octet-stream' });
    res.end(data);
  } catch { res.writeHead(404); res.end(); }
});
await new Promise((ok) => server.listen(0, '127.0.0.1', ok));
const port = server.address().port;
const browser = await chromium.launch({ executablePath: '/usr/bin/chromium-headless-shell',
  args: ['--no-sandbox', '--use-angle=swiftshader', '--enable-unsafe-swiftshader', '--disable-background-networking'] });
try {
  const page = await browser.newPage({ viewport: { width: 640, height: 480 } });
  page.on('pageerror', (e) => console.error('page error:', String(e)));
  await page.goto(`http://127.0.0.1:${port}/${pagePath}`);
  await page.waitForFunction(() => window.xiteReady === true, null, { timeout: 90000 });
  await page.screenshot({ path: out });
} finally {
  await browser.close();
  server.close();
}
