// Opens a recording in Foxglove Studio 1.48 (headless Chromium, the harness that
// shared/tools/foxglove-render/render.sh installs under /tmp/fxharness) several times from
// scratch, seeks, and counts the car's pixels in the 3D panel of every screenshot.
//
//   node foxglove_check.js URL_BASE OUT_DIR OPENS SEEK_FRACTIONS START_RFC3339 [OPEN_TIMES]
//
// URL_BASE: the Studio URL with the data source (…index.html?layoutId=l1&ds=remote-file&ds.url=…).
// SEEK_FRACTIONS: comma-separated fractions of the timeline clicked on after each open.
// OPEN_TIMES: comma-separated RFC 3339 times: extra fresh opens with `&time=` (a deep link).
// Prints one JSON line per screenshot: {"shot", "kind", "car", "after_s", "body_px", "wheel_px", "engine_px", "rig_px"}
// (rig_px: the orange posts of a four-post rig).
const puppeteer = require("puppeteer-core");
const [urlBase, outDir, opensArg, seeksArg, , timesArg] = process.argv.slice(2);
const opens = Number(opensArg || 3);
const seeks = (seeksArg || "").split(",").filter((s) => s).map(Number);
const times = (timesArg || "").split(",").filter((s) => s);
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

// Pixel classes of the scene's colours (body boxes grey-blue, engine red, wheels near black),
// counted in the left part (the 3D panel) below its toolbar and above the playback bar.
function countCar(png, rect) {
  const { w, h, ch, px } = decodePng(png);
  const [x0, y0, x1, y1] = [rect.x, rect.y, rect.x + rect.w, rect.y + rect.h].map((v) => Math.round(v));
  let body = 0, wheel = 0, engine = 0, rig = 0;
  for (let y = Math.max(y0, 0); y < Math.min(y1, h); y++) for (let x = Math.max(x0, 0); x < Math.min(x1, w); x++) {
    const i = (y * w + x) * ch, r = px[i], gg = px[i + 1], b = px[i + 2];
    const mx = Math.max(r, gg, b), mn = Math.min(r, gg, b);
    if (b > r + 6 && b - r < 60 && gg >= r - 4 && mx > 70 && mx < 235 && mx - mn < 70) body++;
    // The rig's posts are orange (before the engine's red, which they would also match).
    else if (r > 140 && gg > 80 && gg < r - 40 && b < gg - 50) rig++;
    else if (r > 110 && r > gg + 50 && r > b + 50) engine++;
    else if (mx < 60 && mx > 18 && mx - mn < 10) wheel++;
  }
  return { body, wheel, engine, rig };
}

async function shoot(browser, url, name, kind, seekFractions) {
  const ctx = await browser.createBrowserContext();
  const page = await ctx.newPage();
  await page.setViewport({ width: 1600, height: 900 });
  await page.goto(url, { waitUntil: "networkidle0", timeout: 90000 });
  await sleep(Number(process.env.WAIT_MS || 3000));
  const out = [];
  // Screenshot until the car is there (or the time is up): a slow load is not a missing car.
  const record = async (shot, kind) => {
    // 60 s: on the shared 2-core machine a deep link took 31 s once (load ~11, another Studio running).
    const t0 = Date.now(), limit = Number(process.env.CAR_TIMEOUT_MS || 60000);
    let r;
    for (;;) {
      const png = await page.screenshot({ path: `${outDir}/${shot}.png` });
      // The 3D panel: the largest canvas whose centre is in the left 60 % of the page.
      const rect = await page.evaluate(() => {
        const r = [...document.querySelectorAll("canvas")].map((c) => c.getBoundingClientRect())
          .filter((r) => r.left + r.width / 2 < 0.6 * window.innerWidth)
          .sort((a, b) => b.width * b.height - a.width * a.height)[0];
        return r ? { x: r.left, y: r.top, w: r.width, h: r.height } : { x: 0, y: 0, w: 0, h: 0 };
      });
      const c = countCar(png, rect);
      const car = c.body >= 3000 && c.wheel >= 200;
      r = { shot, kind, car, after_s: (Date.now() - t0) / 1000, body_px: c.body, wheel_px: c.wheel, engine_px: c.engine, rig_px: c.rig };
      if (car || Date.now() - t0 > limit) break;
      await sleep(1500);
    }
    console.log(JSON.stringify(r));
    out.push(r);
  };
  await record(name, kind);
  for (const [i, f] of seekFractions.entries()) {
    // The scrubber: the 32 px high row of the playback bar at the bottom.
    const box = await page.evaluate(() => {
      const els = [...document.querySelectorAll('div[style*="height: 32px"]')];
      const r = els.map((e) => e.getBoundingClientRect()).filter((r) => r.width > 300 && r.top > 600);
      return r.length ? { x: r[0].left, y: r[0].top, w: r[0].width, h: r[0].height } : null;
    });
    if (!box) { console.log(JSON.stringify({ shot: `${name}-seek${i}`, error: "no scrubber" })); continue; }
    await page.mouse.click(box.x + f * box.w, box.y + box.h / 2);
    await sleep(Number(process.env.SEEK_WAIT_MS || 1500));
    await record(`${name}-seek${i}`, `seek ${f}`);
  }
  await ctx.close();
  return out;
}

(async () => {
  const browser = await puppeteer.launch({
    executablePath: "/usr/bin/chromium", headless: true,
    args: ["--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--window-size=1600,900"],
  });
  try {
    for (let k = 0; k < opens; k++) await shoot(browser, urlBase, `open${k}`, "fresh open", k === 0 ? seeks : []);
    for (const [k, t] of times.entries()) await shoot(browser, `${urlBase}&time=${encodeURIComponent(t)}`, `time${k}`, `open at ${t}`, []);
  } finally {
    await browser.close();
  }
})();
