#!/usr/bin/env python3
"""Checks that an `mmcal report` HTML page renders in headless Chromium.

  scripts/report_browser_check.py REPORT.html [--screenshot OUT.png]
      [--expect-plots N] [--expect-views N] [--window 1280] [--timeout 60]
      [--chromium-flag=--disable-webgl ...]

Runs Chromium twice on the page (file://, no network):
  1. --dump-dom in real time (no virtual time budget): its wall time is the
     load-time figure printed (it includes the browser's start-up), and its
     DOM gives the page's full height (data-page-height, set by report.js);
  2. --dump-dom and --screenshot with a virtual time budget of 10 s, in a
     window WIDTH x full height, so the screenshot holds the whole page and
     the DOM comes from the same layout.
A page taller than 8192 px (what one headless screenshot holds correctly)
takes one more run per further 8192 px tile: a screenshot of a small page
that shows the report in an <iframe> as tall as the report, shifted up.
From run 2's <body> it reads what report/assets/report.js sets: data-errors
(and the messages in <pre id="mmcal-errors">), data-ready, data-plots,
data-views and the page rectangles of every <svg class="plot">
(data-plot-rects) and 3D canvas (data-view-rects). Chromium's stderr lines
of console messages (":CONSOLE") that look like errors, such as uncaught
exceptions, are a second source of errors. It decodes the PNG screenshot
itself and, in each rectangle, counts the pixels that differ from the
rectangle's dominant (background) colour: a plot is rendered when at least
1 % differ, a 3D view when at least 2 % do.

Exit 0 when there is no error, data-ready is set, the counts match the
expectations given and every rectangle is rendered; 1 otherwise, with the
reasons; 2 for bad usage; 77 (a skip) when Chromium is not installed.
Chromium is looked up as $CHROMIUM, then chromium, chromium-browser,
google-chrome on PATH. Python 3 standard library only.
"""
import argparse
import collections
import html.parser
import itertools
import json
import os
import re
import shutil
import signal
import struct
import subprocess
import sys
import tempfile
import time
import zlib

SKIP_EXIT = 77
PLOT_MIN_NONBLANK = 0.01  # share of a plot's pixels that differ from its background
VIEW_MIN_NONBLANK = 0.02  # the same for a 3D view
VIRTUAL_TIME_BUDGET_MS = 10000
# The tallest screenshot Chromium takes correctly here: past 8192 px (SwiftShader's largest
# texture) a headless screenshot repeats the page from its top (Chromium 156). A taller page is
# captured in tiles of at most this height, each an <iframe> of the whole page shifted up.
TILE_HEIGHT_PX = 8192
# Flags for every run: software WebGL (SwiftShader through ANGLE), one CSS px = one screenshot
# pixel, no scroll bars taking width away.
CHROMIUM_FLAGS = [
    "--headless=new", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
    "--hide-scrollbars", "--force-device-scale-factor=1", "--no-first-run",
    "--enable-logging=stderr", "--v=0",
]
# '[pid:tid:date:INFO:CONSOLE:12] "message", source: file:///x.html (12)'; older builds write
# 'INFO:CONSOLE(12)'.
CONSOLE_LINE = re.compile(r':CONSOLE[:(]\d*\)?\] "(.*)", source: (.*)$')
# Console messages that look like errors: uncaught exceptions, anything naming an Error type,
# failed loads, WebGL errors the browser reports. (Chromium's stderr does not say whether a
# message came from console.log or console.error; report.js counts the latter itself.)
CONSOLE_ERROR = re.compile(
    r"^Uncaught|\b\w*Error\b|\berror\b|\bfailed to\b|GL_INVALID|WebGL: |CONTEXT_LOST",
    re.IGNORECASE)


def find_chromium():
    candidates = [os.environ.get("CHROMIUM")] if os.environ.get("CHROMIUM") else []
    candidates += ["chromium", "chromium-browser", "google-chrome", "google-chrome-stable"]
    for name in candidates:
        path = shutil.which(name)
        if path:
            return path
    return None


class ChromiumRun:
    """One headless Chromium run: its stdout (the DOM), stderr lines and wall time."""

    def __init__(self, chromium, url, extra_flags, timeout_s):
        with tempfile.TemporaryDirectory(prefix="mmcal-chromium-") as profile_dir:
            # A fresh profile per run, so that runs in parallel do not share one.
            command = ([chromium] + CHROMIUM_FLAGS + ["--user-data-dir=" + profile_dir]
                       + extra_flags + [url])
            start = time.monotonic()
            # A session of its own, so that a timeout ends Chromium's child processes too.
            process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                       stdin=subprocess.DEVNULL, start_new_session=True)
            try:
                out, err = process.communicate(timeout=timeout_s)
            except subprocess.TimeoutExpired:
                os.killpg(process.pid, signal.SIGKILL)
                process.communicate()
                raise RuntimeError("chromium did not finish within %g s" % timeout_s)
            self.wall_s = time.monotonic() - start
        self.returncode = process.returncode
        self.dom = out.decode("utf-8", "replace")
        self.stderr_lines = err.decode("utf-8", "replace").splitlines()

    def console_errors(self):
        """Console messages on stderr that look like errors, as 'message (source)'."""
        found = []
        for line in self.stderr_lines:
            m = CONSOLE_LINE.search(line)
            if m and CONSOLE_ERROR.search(m.group(1)):
                found.append("%s (%s)" % (m.group(1), m.group(2).split("/")[-1]))
        return found


class BodyParser(html.parser.HTMLParser):
    """The attributes of <body> and the text of <pre id="mmcal-errors">."""

    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.body = None
        self.errors_text = None
        self._in_errors = False

    def handle_starttag(self, tag, attrs):
        if tag == "body" and self.body is None:
            self.body = dict(attrs)
        elif tag == "pre" and dict(attrs).get("id") == "mmcal-errors":
            self._in_errors = True
            self.errors_text = ""

    def handle_endtag(self, tag):
        if tag == "pre":
            self._in_errors = False

    def handle_data(self, data):
        if self._in_errors:
            self.errors_text += data


def parse_dom(dom):
    parser = BodyParser()
    parser.feed(dom)
    parser.close()
    return parser.body or {}, parser.errors_text


def json_rects(body, name):
    """The [[x, y, w, h], ...] list in a body attribute, or None when absent or not JSON."""
    try:
        rects = json.loads(body.get(name, ""))
        return [[float(v) for v in r] for r in rects]
    except (ValueError, TypeError):
        return None


# ---- PNG decoding (8-bit grey, grey + alpha, RGB, RGBA; not interlaced) -----------------------
CHANNELS_OF_COLOR_TYPE = {0: 1, 2: 3, 4: 2, 6: 4}


def unfilter_sub(raw, bpp):
    """Filter 1: each byte plus the byte bpp before it (already unfiltered)."""
    out = bytearray(len(raw))
    for c in range(bpp):
        # The running sum of each channel, modulo 256 (accumulate and map run in C).
        out[c::bpp] = bytes(map((255).__and__, itertools.accumulate(raw[c::bpp])))
    return out


def unfilter_up(raw, prior):
    """Filter 2: each byte plus the byte above, all bytes at once in one big integer with the
    carries between bytes cut (low 7 bits added, top bit by exclusive or)."""
    n = len(raw)
    a = int.from_bytes(raw, "little")
    b = int.from_bytes(prior, "little")
    low7 = int.from_bytes(b"\x7f" * n, "little")
    top = int.from_bytes(b"\x80" * n, "little")
    return bytearray((((a & low7) + (b & low7)) ^ ((a ^ b) & top)).to_bytes(n, "little"))


def unfilter_average(raw, prior, bpp):
    """Filter 3: each byte plus the floor of the mean of the byte before and the byte above."""
    out = bytearray(raw)
    for i in range(bpp):
        out[i] = (raw[i] + (prior[i] >> 1)) & 255
    for i in range(bpp, len(raw)):
        out[i] = (raw[i] + ((out[i - bpp] + prior[i]) >> 1)) & 255
    return out


def unfilter_paeth(raw, prior, bpp):
    """Filter 4: each byte plus whichever of left, above, upper left is nearest to
    left + above - upper left (the PNG specification's Paeth predictor)."""
    out = bytearray(raw)
    for i in range(bpp):
        out[i] = (raw[i] + prior[i]) & 255  # no left or upper left: the predictor is "above"
    for i in range(bpp, len(raw)):
        a, b, c = out[i - bpp], prior[i], prior[i - bpp]
        pa, pb, pc = abs(b - c), abs(a - c), abs(a + b - 2 * c)
        if pa <= pb and pa <= pc:
            predicted = a
        elif pb <= pc:
            predicted = b
        else:
            predicted = c
        out[i] = (raw[i] + predicted) & 255
    return out


def decode_png(path, max_rows=None):
    """Returns (width, height, channels, rows), rows a list of bytearray of width * channels;
    with max_rows, only the first max_rows rows are unfiltered (the others are left out)."""
    with open(path, "rb") as f:
        data = f.read()
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        raise ValueError("%s: not a PNG file" % path)
    pos, idat, header = 8, [], None
    while pos + 8 <= len(data):
        length, kind = struct.unpack(">I4s", data[pos:pos + 8])
        chunk = data[pos + 8:pos + 8 + length]
        pos += 12 + length  # length, type, data, CRC
        if kind == b"IHDR":
            header = struct.unpack(">IIBBBBB", chunk)
        elif kind == b"IDAT":
            idat.append(chunk)
        elif kind == b"IEND":
            break
    if header is None:
        raise ValueError("%s: no IHDR chunk" % path)
    width, height, depth, color_type, _, _, interlace = header
    if depth != 8 or color_type not in CHANNELS_OF_COLOR_TYPE or interlace != 0:
        raise ValueError("%s: bit depth %d, colour type %d, interlace %d; expected 8-bit grey, "
                         "RGB or RGBA, not interlaced" % (path, depth, color_type, interlace))
    channels = CHANNELS_OF_COLOR_TYPE[color_type]
    stride = width * channels
    pixels = zlib.decompress(b"".join(idat))
    if len(pixels) != height * (stride + 1):
        raise ValueError("%s: %d bytes of image data, expected %d"
                         % (path, len(pixels), height * (stride + 1)))
    rows, prior = [], bytearray(stride)
    for y in range(height if max_rows is None else min(max_rows, height)):
        start = y * (stride + 1)
        kind, raw = pixels[start], pixels[start + 1:start + 1 + stride]
        if kind == 0:
            row = bytearray(raw)
        elif kind == 1:
            row = unfilter_sub(raw, channels)
        elif kind == 2:
            row = unfilter_up(raw, prior)
        elif kind == 3:
            row = unfilter_average(raw, prior, channels)
        elif kind == 4:
            row = unfilter_paeth(raw, prior, channels)
        else:
            raise ValueError("%s: row %d has filter type %d" % (path, y, kind))
        rows.append(row)
        prior = row
    return width, height, channels, rows


def nonblank_fraction(image, rect):
    """Share of the pixels inside rect (CSS px = image px, relative to the image's top) that
    differ from the rectangle's most common colour, 1 px in from each edge (edges blend with the
    page), the part inside the image only. Returns (fraction, None), or (None, why) when the
    rectangle cannot be looked at."""
    width, _, channels, rows = image
    height = len(rows)
    x, y, w, h = rect
    if w < 1 or h < 1:
        return None, "zero size (hidden, e.g. in a collapsed section?)"
    x0, y0 = max(int(x) + 1, 0), max(int(y) + 1, 0)
    x1, y1 = min(int(x + w) - 1, width), min(int(y + h) - 1, height)
    if y0 >= height or x0 >= width:
        return None, "outside the screenshot (%d x %d px)" % (width, height)
    if x1 <= x0 or y1 <= y0:
        return None, "too small to look at"
    counts = collections.Counter()
    for row in rows[y0:y1]:
        span = row[x0 * channels:x1 * channels]
        # One tuple per pixel, made by zip over the channels' strided slices (counted in C).
        counts.update(zip(*(span[c::channels] for c in range(channels))))
    total = (x1 - x0) * (y1 - y0)
    return 1 - max(counts.values()) / total, None


def write_png(path, width, channels, rows):
    """Writes 8-bit rows (filter type 0 each) as a PNG file."""
    color_type = {v: k for k, v in CHANNELS_OF_COLOR_TYPE.items()}[channels]

    def chunk(kind, data):
        return (struct.pack(">I", len(data)) + kind + data
                + struct.pack(">I", zlib.crc32(kind + data) & 0xffffffff))
    pixels = zlib.compress(b"".join(b"\0" + bytes(row) for row in rows), 6)
    with open(path, "wb") as f:
        f.write(b"\x89PNG\r\n\x1a\n"
                + chunk(b"IHDR", struct.pack(">IIBBBBB", width, len(rows), 8, color_type,
                                             0, 0, 0))
                + chunk(b"IDAT", pixels) + chunk(b"IEND", b""))


# ---- Capturing the page ----------------------------------------------------------------------
class Tile:
    """One screenshot of the page rows [offset_px, offset_px + height_px)."""

    def __init__(self, offset_px, height_px, path):
        self.offset_px, self.height_px, self.path = offset_px, height_px, path
        self.image = None
        self.rows_needed = 0  # how far down the rectangles looked at in it reach

    def holds(self, rect):
        return self.offset_px <= rect[1] and rect[1] + rect[3] <= self.offset_px + self.height_px

    def overlap(self, rect):
        return (min(rect[1] + rect[3], self.offset_px + self.height_px)
                - max(rect[1], self.offset_px))


def tile_offsets(page_height_px, rects):
    """Tops of the tiles that cover the page, overlapping by the tallest rectangle so that each
    rectangle lies wholly inside one tile (one taller than half a tile is looked at in part)."""
    tallest_px = max([int(r[3]) + 2 for r in rects] + [0])
    step_px = TILE_HEIGHT_PX - min(tallest_px, TILE_HEIGHT_PX // 2)
    offsets = [0]
    while offsets[-1] + TILE_HEIGHT_PX < page_height_px:
        offsets.append(offsets[-1] + step_px)
    return offsets


def tile_page(path, url, width_px, page_height_px, offset_px):
    """Writes a page that shows the report at url in an iframe as tall as the report, shifted up
    by offset_px, so that a window's screenshot holds the report's rows from offset_px on."""
    with open(path, "w", encoding="utf-8") as f:
        f.write('<!DOCTYPE html>\n<html><head><meta charset="utf-8"><style>'
                "html, body { margin: 0; overflow: hidden; } iframe { position: absolute; "
                "left: 0; top: -%dpx; width: %dpx; height: %dpx; border: 0; }</style></head>"
                '<body><iframe src="%s"></iframe></body></html>\n'
                % (offset_px, width_px, page_height_px, html.escape(url)))


def screenshot_runs(chromium, url, args, page_height_px, workdir):
    """Run 2: the DOM and the first tile, in one run. Returns (run, body, errors_text, tile,
    page_height_px); a page that turns out taller than run 1 measured is captured again."""
    for _ in range(2):
        height_px = min(page_height_px, TILE_HEIGHT_PX)
        tile = Tile(0, height_px, os.path.join(workdir, "tile-0.png"))
        run = ChromiumRun(chromium, url, args.chromium_flag + [
            "--window-size=%d,%d" % (args.window, height_px),
            "--virtual-time-budget=%d" % VIRTUAL_TIME_BUDGET_MS,
            "--screenshot=" + tile.path, "--dump-dom"], args.timeout)
        body, errors_text = parse_dom(run.dom)
        measured_px = int(float(body.get("data-page-height", "0") or 0))
        if measured_px <= height_px or height_px == TILE_HEIGHT_PX:
            return run, body, errors_text, tile, max(page_height_px, measured_px)
        page_height_px = measured_px
    return run, body, errors_text, tile, page_height_px


def main():
    parser = argparse.ArgumentParser(
        description="Checks that an mmcal report renders in headless Chromium.")
    parser.add_argument("report", help="the report's HTML file")
    parser.add_argument("--screenshot", help="where to write the full-page PNG (default: none)")
    parser.add_argument("--expect-plots", type=int, help="the number of svg.plot expected")
    parser.add_argument("--expect-views", type=int, help="the number of 3D views expected")
    parser.add_argument("--window", type=int, default=1280, help="window width, CSS px")
    parser.add_argument("--timeout", type=float, default=60, help="per Chromium run, s")
    parser.add_argument("--chromium-flag", action="append", default=[],
                        help="an extra Chromium flag for every run (e.g. --disable-webgl)")
    args = parser.parse_args()
    check_start = time.monotonic()
    if not os.path.isfile(args.report):
        parser.error("%s: no such file" % args.report)
    chromium = find_chromium()
    if chromium is None:
        print("report_browser_check: chromium not found (apt-get install chromium, or set "
              "CHROMIUM); skipping", file=sys.stderr)
        return SKIP_EXIT
    url = "file://" + os.path.abspath(args.report)
    with tempfile.TemporaryDirectory(prefix="mmcal-report-check-") as workdir:
        try:
            return check(chromium, url, args, workdir, check_start)
        except (RuntimeError, OSError) as e:
            print("FAIL: %s" % e)
            return 1


def check(chromium, url, args, workdir, check_start):
    failures = []

    # Run 1: real time, for the load time and the page height.
    timing_run = ChromiumRun(chromium, url, args.chromium_flag + [
        "--window-size=%d,800" % args.window, "--dump-dom"], args.timeout)
    timing_body, _ = parse_dom(timing_run.dom)
    page_height_px = int(float(timing_body.get("data-page-height", "0") or 0))
    if page_height_px <= 0:
        page_height_px = 2000  # report.js had not finished by the load event; run 2 measures

    # Run 2: virtual time, the DOM and the first tile of the same layout.
    run, body, errors_text, first_tile, page_height_px = screenshot_runs(
        chromium, url, args, page_height_px, workdir)
    runs = [timing_run, run]

    # Errors, both sources.
    page_errors = [line for line in (errors_text or "").splitlines() if line.strip()]
    if "data-errors" not in body:
        failures.append("no data-errors on <body>: report.js did not run")
    elif body["data-errors"] != "0":
        failures.append("%s error(s) in the page" % body["data-errors"])
    ready = body.get("data-ready") == "1"
    if not ready:
        failures.append("data-ready is not set: the page did not finish rendering")

    # Counts.
    def count(name):
        try:
            return int(body.get(name, ""))
        except ValueError:
            return None
    plots, views = count("data-plots"), count("data-views")
    for label, found, expected in (("plots", plots, args.expect_plots),
                                   ("views", views, args.expect_views)):
        if expected is not None and found != expected:
            failures.append("%s: %s found, %d expected" % (
                label, "none" if found is None else found, expected))

    # The rectangles, each assigned to a tile that holds it (the first one, on most pages).
    checks = []  # (label, index, rect, minimum share, tile)
    for label, attribute, minimum in (("plot", "data-plot-rects", PLOT_MIN_NONBLANK),
                                      ("view", "data-view-rects", VIEW_MIN_NONBLANK)):
        rects = json_rects(body, attribute)
        if rects is None:
            if ready:
                failures.append("no %s on <body>" % attribute)
            continue
        checks += [(label, i, r, minimum) for i, r in enumerate(rects, start=1)]
    tiles = [first_tile]
    for offset_px in tile_offsets(page_height_px, [c[2] for c in checks])[1:]:
        tile = Tile(offset_px, min(TILE_HEIGHT_PX, page_height_px - offset_px),
                    os.path.join(workdir, "tile-%d.png" % offset_px))
        wrapper = os.path.join(workdir, "tile-%d.html" % offset_px)
        tile_page(wrapper, url, args.window, page_height_px, offset_px)
        runs.append(ChromiumRun(chromium, "file://" + wrapper, args.chromium_flag + [
            "--window-size=%d,%d" % (args.window, tile.height_px),
            "--virtual-time-budget=%d" % VIRTUAL_TIME_BUDGET_MS,
            "--screenshot=" + tile.path], args.timeout))
        tiles.append(tile)
    assigned = []
    for label, i, rect, minimum in checks:
        tile = next((t for t in tiles if t.holds(rect)), None) or max(
            tiles, key=lambda t: t.overlap(rect))
        tile.rows_needed = max(tile.rows_needed, int(rect[1] + rect[3]) + 1 - tile.offset_px)
        assigned.append((label, i, rect, minimum, tile))

    # Pixels: decode what the rectangles need (everything when the screenshot is kept).
    decode_start = time.monotonic()
    for tile in tiles:
        if not os.path.exists(tile.path):
            failures.append("chromium wrote no screenshot for the rows from %d px"
                            % tile.offset_px)
        elif tile.rows_needed > 0 or args.screenshot:
            try:
                tile.image = decode_png(tile.path, None if args.screenshot else tile.rows_needed)
            except (ValueError, zlib.error) as e:
                failures.append(str(e))
    decode_s = time.monotonic() - decode_start
    rect_lines = []
    for label, i, rect, minimum, tile in assigned:
        where = "[%s]" % ", ".join("%g" % round(v) for v in rect)
        if tile.image is None:
            continue
        shifted = [rect[0], rect[1] - tile.offset_px, rect[2], rect[3]]
        fraction, why = nonblank_fraction(tile.image, shifted)
        if fraction is None:
            verdict = "NOT CHECKED: " + why
            failures.append("%s %d %s: %s" % (label, i, where, why))
        elif fraction < minimum:
            verdict = "%.2f %% non-blank, BLANK (under %g %%)" % (100 * fraction, 100 * minimum)
            failures.append("%s %d %s is blank" % (label, i, where))
        else:
            verdict = "%.2f %% non-blank, rendered" % (100 * fraction)
        rect_lines.append("    %s %d %s: %s" % (label, i, where, verdict))

    # Console errors from every run, the same message once.
    console_errors = list(dict.fromkeys(e for r in runs for e in r.console_errors()))
    if console_errors:
        failures.append("%d console message(s) that look like errors" % len(console_errors))

    # The full-page screenshot: the one tile, or the tiles joined.
    if args.screenshot and all(t.image for t in tiles):
        if len(tiles) == 1:
            shutil.copyfile(first_tile.path, args.screenshot)
        else:
            rows = []
            for tile in tiles:
                rows += tile.image[3][len(rows) - tile.offset_px:]
            write_png(args.screenshot, first_tile.image[0], first_tile.image[2],
                      rows[:page_height_px])

    # The report.
    def ms(name, source):
        return ("%s ms" % source[name]) if name in source else "-"
    print("report_browser_check: %s" % args.report)
    print("  chromium: %s, window %d px wide, page %d px tall (%d screenshot tile(s))"
          % (chromium, args.window, page_height_px, len(tiles)))
    print("  errors: %d in the page (report.js), %d on the console (stderr)"
          % (len(page_errors), len(console_errors)))
    for message in page_errors[:20]:
        print("    page: %s" % message)
    for message in console_errors[:20]:
        print("    console: %s" % message)
    print("  ready: %s" % ("yes" if ready else "NO"))
    for label, found, expected in (("plots", plots, args.expect_plots),
                                   ("views", views, args.expect_views)):
        print("  %s: %s found, %s expected" % (label, "none" if found is None else found,
                                               "-" if expected is None else expected))
    for line in rect_lines:
        print(line)
    print("  timing: chromium wall time %.2f s for the page in real time (includes the "
          "browser's start-up)" % timing_run.wall_s)
    print("    page clock (real time run): DOMContentLoaded %s, rendered %s, load %s"
          % (ms("data-dom-ready-ms", timing_body), ms("data-render-ms", timing_body),
             ms("data-load-ms", timing_body)))
    first_paint = ms("data-first-paint-ms", body)
    print("    page clock (virtual time run): first contentful paint %s, first frame after "
          "load %s" % (first_paint if first_paint != "-" else "not reported",
                       ms("data-first-frame-ms", body)))
    print("  screenshot: %s (pixels decoded in %.2f s)"
          % (args.screenshot if args.screenshot and os.path.exists(args.screenshot) else "none",
             decode_s))
    print("  check time: %.1f s" % (time.monotonic() - check_start))
    if failures:
        print("FAIL: " + "; ".join(failures))
        return 1
    print("PASS")
    return 0


if __name__ == "__main__":
    sys.exit(main())
