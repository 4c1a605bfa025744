#!/usr/bin/python3
"""Checks the HTML report of `warpcubes extract --report` against the --stats JSON of the same run.

Default mode, for a warped run, a --no-warp run (triangles over the bound) and a file with a hostile
name and anisotropic spacing:
- the page is well-formed: parsed as XML, and by html.parser with every start tag closed in order;
- it is self-contained: no http:// or https:// anywhere, no <script>, <link>, <img>, <iframe>, url();
- inline SVG charts are present with axis labels;
- every element with data-key="PATH" has data-value equal to the JSON value at PATH, and its shown
  text is that number rounded; the headline numbers are all present;
- the table of triangles over the bound says "none" or lists min(count, 100) rows, each B > 1.5;
- the input's file name is escaped (it reads back as the name).

--render: renders the warped report with headless Chromium and checks a non-blank PNG came out
(skipped, exit 77, without Chromium).
"""
import html.parser
import json
import math
import os
import shutil
import struct
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET

failures = []


def check(condition, what):
    if not condition:
        failures.append(what)
        print(f"FAIL: {what}")


def flatten(value, prefix="", out=None):
    """{"a": {"b": [1, 2]}} -> {"a.b.0": 1, "a.b.1": 2}."""
    out = {} if out is None else out
    if isinstance(value, dict):
        for k, v in value.items():
            flatten(v, f"{prefix}{k}.", out)
    elif isinstance(value, list):
        for i, v in enumerate(value):
            flatten(v, f"{prefix}{i}.", out)
    else:
        out[prefix[:-1]] = value
    return out


class StrictParser(html.parser.HTMLParser):
    """Every start tag closed by its own end tag, or written self-closing; collects data-key cells."""

    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.stack, self.errors, self.keyed, self.tags = [], [], [], []
        self._text = None

    def handle_starttag(self, tag, attrs):
        self.tags.append(tag)
        self.stack.append(tag)
        attrs = dict(attrs)
        if "data-key" in attrs:
            self.keyed.append([attrs["data-key"], attrs.get("data-value"), "", len(self.stack)])

    def handle_startendtag(self, tag, attrs):
        self.tags.append(tag)

    def handle_endtag(self, tag):
        if not self.stack or self.stack[-1] != tag:
            self.errors.append(f"</{tag}> closes <{self.stack[-1] if self.stack else None}>")
            return
        depth = len(self.stack)
        self.stack.pop()
        for item in self.keyed:
            if item[3] == depth:
                item[3] = -1  # closed

    def handle_data(self, data):
        for item in self.keyed:
            if item[3] > 0:
                item[2] += data


def shown_matches(shown, value):
    """The text shown for a number is the JSON value printed with some number of significant digits
    (as %g does), or a word for the special values."""
    shown = shown.strip()
    if value is None:
        return shown in ("inf", "n/a", "nan")
    if isinstance(value, bool):
        return False
    if shown == "n/a":
        return value == -1
    if shown == "none":
        return value == 0
    if isinstance(value, int):
        return shown == str(value)
    if any(f"{value:.{n}g}" == shown for n in range(1, 18)):
        return True
    # The page rounds the full double; the JSON holds it to its own precision (about 6 digits), so
    # a value near a rounding boundary may round the other way here: allow half a unit of the shown
    # text's last digit, plus the JSON's rounding.
    try:
        x = float(shown)
    except ValueError:
        return False
    mantissa = shown.lower().split("e")[0].lstrip("-+").replace(".", "").lstrip("0")
    if x == 0 or not mantissa:
        return abs(value) <= 1e-6
    unit = 10 ** (math.floor(math.log10(abs(x))) - len(mantissa) + 1)
    return abs(x - value) <= 0.5 * unit + 1e-6 * abs(value)


def check_report(label, page, stats, expect_over_bound):
    text = page.decode("utf-8")
    for bad in ("http://", "https://", "<script", "<link", "<img", "<iframe", "url(", "@import", "<object", "<embed"):
        check(bad not in text.lower(), f"{label}: page contains {bad!r}")
    # Well-formed XML (the doctype aside).
    try:
        root = ET.fromstring(text.replace("<!DOCTYPE html>", "", 1))
        check(root.tag == "html", f"{label}: root element is html")
        svgs = root.findall(".//svg")
        check(len(svgs) >= 3, f"{label}: at least three inline SVG charts, got {len(svgs)}")
        for svg in svgs:
            check(len(svg.findall(".//text")) >= 3, f"{label}: an SVG chart has axis and tick labels")
    except ET.ParseError as e:
        check(False, f"{label}: not well-formed XML: {e}")
    parser = StrictParser()
    parser.feed(text)
    parser.close()
    check(not parser.errors, f"{label}: tag nesting errors {parser.errors[:3]}")
    check(not parser.stack, f"{label}: unclosed tags {parser.stack}")
    check("svg" in parser.tags and "style" in parser.tags, f"{label}: inline svg and style present")

    flat = flatten(stats)
    keys = {}
    for key, value, shown, _ in parser.keyed:
        keys.setdefault(key, []).append((value, shown))
        check(key in flat, f"{label}: data-key {key} is not in the stats JSON")
        if key not in flat:
            continue
        expected = flat[key]
        if expected is None:
            check(value == "null", f"{label}: {key} data-value {value} but JSON null")
        elif isinstance(expected, bool):
            check(False, f"{label}: {key} is a boolean")
        else:
            check(value is not None and float(value) == float(expected),
                  f"{label}: {key} data-value {value} but JSON {expected}")
        check(shown_matches(shown, expected), f"{label}: {key} shows {shown!r} for {expected}")
    required = ["triangles", "vertices", "min_angle_deg", "max_angle_deg", "b_max", "b_mean", "b_p50",
                "b_over_1_5", "shortest_edge", "min_altitude", "zero_area"]
    required = [f"quality.{k}" for k in required]
    required += [f"quality.min_angle_histogram.{i}" for i in range(10)]
    required += [f"quality.b_histogram.{i}" for i in range(5)]
    required += ["timings_s.read", "timings_s.extract", "timings_s.write", "timings_s.total", "iso",
                 "dims.0", "dims.1", "dims.2", "spacing.0", "origin.2"]
    if stats["warped"]:
        required += ["quality_before_warp.b_max", "quality_before_warp.b_histogram.4", "timings_s.warp",
                     "warp.timings_s.short_edges", "warp.timings_s.altitudes", "warp.timings_s.final_short_edges",
                     "warp.timings_s.repair", "warp.clusters.one_edge", "warp.repair_flips", "warp.max_displacement"]
    if "quality_world" in stats:
        required += ["quality_world.b_max"]
    for key in required:
        check(key in keys, f"{label}: the page shows no {key}")

    # The over-bound table.
    count = stats["quality"]["b_over_1_5"]
    check((count > 0) == expect_over_bound, f"{label}: test run has {count} triangles over the bound")
    try:
        root = ET.fromstring(text.replace("<!DOCTYPE html>", "", 1))
        table = root.find(".//table[@id='over-bound']")
        if count == 0:
            check(table is None and ">none</p>" in text, f"{label}: says none when no triangle is over the bound")
        else:
            rows = table.findall("./tbody/tr") if table is not None else []
            check(len(rows) == min(count, 100), f"{label}: {len(rows)} over-bound rows for {count}")
            for row in rows:
                cells = [c.text for c in row.findall("td")]
                check(len(cells) == 5 and float(cells[4]) > 1.5, f"{label}: over-bound row {cells}")
            if count > 100:
                check("the first 100" in text, f"{label}: says the list is capped")
    except ET.ParseError:
        pass


def run(cli, *args):
    result = subprocess.run([cli, *args, "--quiet"], capture_output=True)
    if result.returncode != 0:
        print(result.stderr.decode(errors="replace"))
    return result.returncode


def write_npy(path):
    """A 20x16x12 float32 sphere-like field, written as .npy by hand (no numpy needed)."""
    nx, ny, nz = 20, 16, 12
    header = "{'descr': '<f4', 'fortran_order': False, 'shape': (%d, %d, %d), }" % (nx, ny, nz)
    header += " " * (63 - (len(header) + 10) % 64) + "\n"
    values = []
    for i in range(nx):
        for j in range(ny):
            for k in range(nz):
                values.append(30 - ((i - 9.5) ** 2 + (j - 7.3) ** 2 + (k - 5.6) ** 2))
    with open(path, "wb") as f:
        f.write(b"\x93NUMPY\x01\x00" + struct.pack("<H", len(header)) + header.encode("latin-1"))
        f.write(struct.pack("<%df" % len(values), *values))


def render(cli, tmp):
    chromium = shutil.which("chromium") or ("/usr/bin/chromium" if os.path.exists("/usr/bin/chromium") else None)
    if chromium is None:
        print("skipped: chromium is not installed")
        return 77
    page = os.path.join(tmp, "report.html")
    if run(cli, "extract", "--field", "gyroid:40", "--report", page) != 0:
        return 1
    png = os.path.join(tmp, "report.png")
    env = dict(os.environ, HOME=tmp)
    subprocess.run([chromium, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
                    f"--user-data-dir={os.path.join(tmp, 'profile')}", f"--screenshot={png}",
                    "--window-size=1200,2400", "file://" + page], env=env, capture_output=True, timeout=180)
    check(os.path.exists(png), "chromium wrote a screenshot")
    if not os.path.exists(png):
        return 1
    data = open(png, "rb").read()
    check(data[:8] == b"\x89PNG\r\n\x1a\n", "the screenshot is a PNG")
    width, height = struct.unpack(">II", data[16:24])
    check((width, height) == (1200, 2400), f"screenshot size {width}x{height}")
    try:
        from PIL import Image
    except ImportError:
        check(len(data) > 20000, "the screenshot is not trivially small")
    else:
        image = Image.open(png).convert("RGB")
        colours = image.getcolors(maxcolors=1 << 20) or []
        background = max(colours)[1] if colours else None
        pixels = width * height
        non_background = pixels - max(colours)[0] if colours else 0
        check(len(colours) > 50, f"the screenshot has {len(colours)} colours (blank page?)")
        check(non_background > pixels // 10, f"{non_background} of {pixels} pixels differ from the background {background}")
        # The bar charts' blue must be on the page.
        check(any(abs(c[0] - 0x2f) < 8 and abs(c[1] - 0x7f) < 8 and abs(c[2] - 0xc1) < 8 for _, c in colours),
              "the chart bars are drawn")
    return 1 if failures else 0


def main():
    cli = sys.argv[1]
    tmp = tempfile.mkdtemp(prefix="warpcubes_report_")
    try:
        if "--render" in sys.argv[2:]:
            code = render(cli, tmp)
            if code == 0:
                print("the report renders in headless Chromium")
            return code
        cases = [
            ("warped", ["--field", "gyroid:40"], False),
            ("no-warp", ["--field", "torus:24", "--no-warp"], True),
            ("tiny epsilon and eta", ["--field", "blobs:24", "--epsilon", "0.01", "--eta", "0.01"], None),
        ]
        hostile = os.path.join(tmp, 'scan <b>&amp; "x" \'y\'.npy')
        write_npy(hostile)
        cases.append(("hostile file name", [hostile], False))
        for label, args, over in cases:
            page, stats = os.path.join(tmp, "r.html"), os.path.join(tmp, "r.json")
            check(run(cli, "extract", *args, "-o", os.path.join(tmp, "m.ply"), "--stats", stats, "--report", page) == 0,
                  f"{label}: extract ran")
            doc = json.load(open(stats))
            if over is None:
                over = doc["quality"]["b_over_1_5"] > 0
            check_report(label, open(page, "rb").read(), doc, over)
            if label == "hostile file name":
                root = ET.fromstring(open(page, encoding="utf-8").read().replace("<!DOCTYPE html>", "", 1))
                check(root.find("./head/title").text == "warpcubes report: " + hostile, "the title holds the escaped name")
                check(open(page, encoding="utf-8").read().count("<b>") == 0, "the name's <b> is escaped")
        # A name that is not UTF-8 still gives valid UTF-8 and XML.
        odd = os.path.join(os.fsencode(tmp), b"odd\xff\xfe.npy")
        write_npy(odd)
        page = os.path.join(tmp, "odd.html")
        check(subprocess.run([cli, "extract", odd, "--report", page, "--quiet"]).returncode == 0, "odd name: ran")
        odd_text = open(page, "rb").read().decode("utf-8")  # raises on invalid UTF-8
        check("odd\ufffd\ufffd.npy" in odd_text, "odd name: invalid bytes shown as U+FFFD")
        ET.fromstring(odd_text.replace("<!DOCTYPE html>", "", 1))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    if failures:
        print(f"{len(failures)} check(s) failed")
        return 1
    print("the reports are well-formed, self-contained and agree with the stats")
    return 0


if __name__ == "__main__":
    sys.exit(main())
