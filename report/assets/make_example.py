#!/usr/bin/env python3
"""Builds a small sample report page for testing the report assets by hand.

Inlines three.min.js, OrbitControls.js (Debian's libjs-three), report.css,
report.js and viewer.js into one self-contained HTML file, in the order and
structure that `mmcal report` writes (report/assets/README.md), with two
<svg class="plot"> figures and one cloud view of random points on the faces
of a 2 m x 1 m x 0.5 m box with rgb and error_m fields (a few error_m NaN).

  report/assets/make_example.py [--out /tmp/report_example.html]
      [--points 50000] [--three /usr/share/javascript/three]
      [--broken js-error|blank-svg|missing-cloud|bad-cloud] [--color-mode error]

--broken makes a deliberately broken page for testing
scripts/report_browser_check.py: a script that throws, a plot drawn empty,
a cloud view whose JSON is missing, or a cloud whose positions are short.
Python 3 standard library only.
"""
import argparse
import base64
import html
import json
import os
import random
import re
import struct
import sys

ASSETS_DIR = os.path.dirname(os.path.abspath(__file__))
BROKEN_KINDS = ["js-error", "blank-svg", "missing-cloud", "bad-cloud"]


def read(path):
    with open(path, encoding="utf-8") as f:
        return f.read()


def inline_script(code):
    # "</script" inside the code would end the element early; "<\/script" is the same
    # string to JavaScript.
    return "<script>\n" + re.sub(r"</(script)", r"<\\/\1", code, flags=re.I) + "\n</script>\n"


def inline_style(css):
    return "<style>\n" + re.sub(r"</(style)", r"<\\/\1", css, flags=re.I) + "\n</style>\n"


def b64(data):
    return base64.b64encode(data).decode("ascii")


def box_cloud(count, rng):
    """Points on the faces of a box, rgb by face, error_m growing along x, some NaN."""
    size_m = (2.0, 1.0, 0.5)
    positions, rgb, error_m = [], bytearray(), []
    face_rgb = [(200, 80, 60), (60, 160, 90), (70, 110, 200),
                (220, 180, 60), (150, 90, 180), (90, 190, 200)]
    for _ in range(count):
        axis = rng.randrange(3)
        side = rng.randrange(2)
        p = [rng.uniform(-s / 2, s / 2) for s in size_m]
        p[axis] = (side - 0.5) * size_m[axis]
        positions.extend(p)
        shade = 0.75 + 0.25 * rng.random()
        rgb.extend(int(c * shade) for c in face_rgb[2 * axis + side])
        e = 0.0005 + 0.002 * (p[0] / size_m[0] + 0.5) + abs(rng.gauss(0, 0.0004))
        error_m.append(float("nan") if rng.random() < 0.01 else e)
    return {
        "count": count,
        "positions": b64(struct.pack("<%df" % len(positions), *positions)),
        "rgb": b64(bytes(rgb)),
        "error_m": b64(struct.pack("<%df" % len(error_m), *error_m)),
        "frame": "cloud",
        "units": "m",
    }


def histogram_svg(values, title, units, blank=False):
    """A bar chart of values (already in display units) as <svg class="plot">."""
    w, h, left, bottom = 640, 260, 48, 36
    bins = 24
    lo, hi = min(values), max(values)
    counts = [0] * bins
    for v in values:
        counts[min(int((v - lo) / (hi - lo) * bins), bins - 1)] += 1
    top = max(counts)
    parts = ['<svg class="plot" viewBox="0 0 %d %d" width="%d" height="%d" role="img" '
             'aria-label="%s">' % (w, h, w, h, html.escape(title))]
    if not blank:
        plot_w, plot_h = w - left - 12, h - bottom - 12
        for i, c in enumerate(counts):
            bar_h = plot_h * c / top
            parts.append('<rect x="%.1f" y="%.1f" width="%.1f" height="%.1f" fill="#3b6ea8"/>'
                         % (left + i * plot_w / bins, 12 + plot_h - bar_h,
                            plot_w / bins - 1, bar_h))
        parts.append('<line x1="%d" y1="%d" x2="%d" y2="%d" stroke="#333"/>'
                     % (left, h - bottom, w - 12, h - bottom))
        parts.append('<text x="%d" y="%d">%.3g</text>' % (left, h - bottom + 16, lo))
        parts.append('<text x="%d" y="%d" text-anchor="end">%.3g</text>'
                     % (w - 12, h - bottom + 16, hi))
        parts.append('<text x="%d" y="%d" text-anchor="middle">%s (%s)</text>'
                     % (w / 2, h - 6, html.escape(title), units))
    parts.append("</svg>")
    return "\n".join(parts)


def scatter_svg(rng):
    """Residual scatter (du, dv) in px as <svg class="plot">."""
    w, h = 360, 360
    parts = ['<svg class="plot" viewBox="0 0 %d %d" width="%d" height="%d" role="img" '
             'aria-label="corner residuals">' % (w, h, w, h)]
    parts.append('<line x1="0" y1="180" x2="360" y2="180" stroke="#bbb"/>')
    parts.append('<line x1="180" y1="0" x2="180" y2="360" stroke="#bbb"/>')
    for _ in range(400):
        du, dv = rng.gauss(0, 0.25), rng.gauss(0, 0.2)
        parts.append('<circle cx="%.1f" cy="%.1f" r="2" fill="#b3261e" fill-opacity="0.6"/>'
                     % (180 + du * 120, 180 - dv * 120))
    parts.append('<text x="6" y="16">du, dv (px); 1 px = 120 units</text>')
    parts.append("</svg>")
    return "\n".join(parts)


def page(args):
    rng = random.Random(1)
    three = read(os.path.join(args.three, "three.min.js"))
    orbit = read(os.path.join(args.three, "examples/js/controls/OrbitControls.js"))
    css = read(os.path.join(ASSETS_DIR, "report.css"))
    report_js = read(os.path.join(ASSETS_DIR, "report.js"))
    viewer_js = read(os.path.join(ASSETS_DIR, "viewer.js"))
    cloud = box_cloud(args.points, rng)
    if args.broken == "bad-cloud":
        cloud["positions"] = cloud["positions"][: len(cloud["positions"]) // 2]
    residuals_px = [abs(rng.gauss(0, 0.3)) for _ in range(3000)]

    out = ['<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
           '<meta name="viewport" content="width=device-width, initial-scale=1">\n'
           "<title>mmcal report: example run</title>\n"]
    out.append(inline_style(css))
    out.append(inline_script(report_js))
    out.append("</head>\n<body>\n")
    out.append('<header><h1>Calibration report: example run</h1>\n<dl class="meta">'
               "<dt>run</dt><dd><code>out/example</code></dd>"
               "<dt>status</dt><dd><span class=\"badge ok\">ok</span></dd></dl></header>\n")
    out.append('<section><h2>Stages</h2>\n<table><thead><tr><th>stage</th><th>status</th>'
               '<th class="num">time <span class="unit">(s)</span></th>'
               '<th class="num">RMS <span class="unit">(px)</span></th></tr></thead><tbody>'
               '<tr><td>stereo</td><td><span class="badge ok">ok</span></td>'
               '<td class="num">12.4</td><td class="num">0.214</td></tr>'
               '<tr><td>lidar</td><td><span class="badge failed">failed</span></td>'
               '<td class="num">3.1</td><td class="num"></td></tr>'
               '<tr><td>colour</td><td><span class="badge skipped">skipped</span></td>'
               '<td class="num"></td><td class="num"></td></tr>'
               "</tbody></table>\n</section>\n")
    out.append("<section><h2>Corner residuals</h2>\n<figure>"
               + histogram_svg(residuals_px, "|residual|", "px", args.broken == "blank-svg")
               + "<figcaption>Figure 1. Corner residual magnitudes, all views.</figcaption>"
               "</figure>\n<figure>" + scatter_svg(rng)
               + "<figcaption>Figure 2. Corner residuals (du, dv).</figcaption></figure>\n"
               "</section>\n")
    out.append('<section><h2>Coloured cloud</h2>\n<figure><div class="cloud-view" '
               'data-cloud="cloud-example" data-color-mode="%s"></div>\n' % args.color_mode)
    if args.broken != "missing-cloud":
        out.append('<script type="application/json" id="cloud-example">')
        out.append(re.sub(r"</", r"<\\/", json.dumps(cloud)))
        out.append("</script>\n")
    out.append("<figcaption>Figure 3. %d points on a box's faces; error vs reference "
               "grows along x.</figcaption></figure>\n</section>\n" % args.points)
    if args.broken == "js-error":
        out.append(inline_script("document.getElementById('no-such-element').remove();"))
    out.append(inline_script(three))
    out.append(inline_script(orbit))
    out.append(inline_script(viewer_js))
    out.append("</body>\n</html>\n")
    return "".join(out)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", default="/tmp/report_example.html")
    parser.add_argument("--points", type=int, default=50000)
    parser.add_argument("--three", default="/usr/share/javascript/three",
                        help="folder of three.min.js and examples/js/controls/OrbitControls.js")
    parser.add_argument("--broken", choices=BROKEN_KINDS)
    parser.add_argument("--color-mode", default="rgb", choices=["rgb", "error", "sigma"],
                        help="the view's initial colour mode (data-color-mode)")
    args = parser.parse_args()
    if not os.path.exists(os.path.join(args.three, "three.min.js")):
        sys.exit("%s/three.min.js not found (apt-get install libjs-three)" % args.three)
    text = page(args)
    with open(args.out, "w", encoding="utf-8") as f:
        f.write(text)
    print("%s: %d bytes" % (args.out, len(text.encode("utf-8"))))


if __name__ == "__main__":
    main()
