// Opens URL in Foxglove Studio 1.48 (headless) with a one-plot layout and, every STEP s up to
// LIMIT s after the page load, measures how far along the panel's width the plotted line
// reaches (coloured pixels in the plot canvas): prints {t_s, fraction} lines.
const puppeteer = require("puppeteer-core");
const [url, outDir, stepArg, limitArg] = process.argv.slice(2);
const step = Number(stepArg || 5), limit = Number(limitArg || 150);
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));
// A PNG decoder for the screenshots (8-bit RGB/RGBA, not interlaced).
function decodePng(buf) {
  const zlib = require("zlib");
  buf = Buffer.from(buf);
  let pos = 8, w = 0, h = 0, ch = 0;
  const idat = [];
  while (pos < buf.length) {
    const len = buf.readUInt32BE(pos), type = buf.toString("ascii", pos + 4, pos + 8);
    const data = buf.subarray(pos + 8, pos + 8 + len);
    if (type === "IHDR") {
      w = data.readUInt32BE(0); h = data.readUInt32BE(4);
      if (data[8] !== 8 || data[12] !== 0) throw new Error("unsupported PNG");
      ch = { 2: 3, 6: 4 }[data[9]];
    } else if (type === "IDAT") idat.push(data);
    pos += 12 + len;
  }
  const raw = zlib.inflateSync(Buffer.concat(idat));
  const stride = w * ch, px = Buffer.alloc(h * stride);
  for (let y = 0; y < h; y++) {
    const f = raw[y * (stride + 1)], src = raw.subarray(y * (stride + 1) + 1, (y + 1) * (stride + 1));
    for (let x = 0; x < stride; x++) {
      const a = x >= ch ? px[y * stride + x - ch] : 0, b = y > 0 ? px[(y - 1) * stride + x] : 0;
      const c = x >= ch && y > 0 ? px[(y - 1) * stride + x - ch] : 0;
      let v = src[x];
      if (f === 1) v += a; else if (f === 2) v += b; else if (f === 3) v += (a + b) >> 1;
      else if (f === 4) { const p = a + b - c, pa = Math.abs(p - a), pb = Math.abs(p - b), pc = Math.abs(p - c);
        v += pa <= pb && pa <= pc ? a : pb <= pc ? b : c; }
      px[y * stride + x] = v & 255;
    }
  }
  return { w, h, ch, px };
}


(async () => {
  const browser = await puppeteer.launch({ executablePath: "/usr/bin/chromium", headless: true,
    args: ["--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--window-size=1600,900"] });
  const page = await browser.newPage();
  await page.setViewport({ width: 1600, height: 900 });
  const t0 = Date.now();
  await page.goto(url, { waitUntil: "domcontentloaded", timeout: 90000 });
  for (let k = 1; (Date.now() - t0) / 1000 < limit; k++) {
    while ((Date.now() - t0) / 1000 < k * step) await sleep(200);
    const rect = await page.evaluate(() => {
      const r = [...document.querySelectorAll("canvas")].map((c) => c.getBoundingClientRect())
        .sort((a, b) => b.width * b.height - a.width * a.height)[0];
      return r ? { x: r.left, y: r.top, w: r.width, h: r.height } : null;
    });
    const png = await page.screenshot();
    let r = null;
    if (rect) {
      const { w, ch, px } = decodePng(png);
      let x0 = 1e9, x1 = -1;
      for (let y = Math.round(rect.y); y < rect.y + rect.h; y++) for (let x = Math.round(rect.x); x < rect.x + rect.w; x++) {
        const i = (y * w + x) * ch, mx = Math.max(px[i], px[i + 1], px[i + 2]), mn = Math.min(px[i], px[i + 1], px[i + 2]);
        if (mx - mn > 80) { x0 = Math.min(x0, x); x1 = Math.max(x1, x); }
      }
      r = { left: Math.round(rect.x), width: Math.round(rect.w), x0, x1 };
    }
    const t = (Date.now() - t0) / 1000;
    require("fs").writeFileSync(`${outDir}/plot-${String(Math.round(t)).padStart(3, "0")}.png`, png);
    console.log(JSON.stringify({ t_s: Math.round(t), canvas: r }));
  }
  await browser.close();
})();
