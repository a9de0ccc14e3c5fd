"""System tier, gyro-eval's figures: drawn by the real binary, rendered to PNG
by rsvg-convert (Debian's librsvg2-bin), and the pixels checked for the axes
and one line per method, in the colour each method has.

Run by ctest with GYRO_EVAL (the binary) and GYROD_SOURCE_DIR set.
"""
import os
import re
import struct
import subprocess
import tempfile
import unittest
import zlib

GYRO_EVAL = os.environ.get("GYRO_EVAL", "")
SOURCE_DIR = os.environ.get("GYROD_SOURCE_DIR", "")
# model/lab/plot.cpp's colours.
COLORS = {"mean": (0x1F, 0x77, 0xB4), "median": (0xFF, 0x7F, 0x0E), "huber": (0x2C, 0xA0, 0x2C),
          "kalman": (0xD6, 0x27, 0x28), "cnn": (0x94, 0x67, 0xBD)}
SHADE = (0xE8, 0xE8, 0xE8)


def read_png(path):
    """(width, height, rows of (r, g, b)) of an 8-bit RGB or RGBA, non-interlaced PNG."""
    with open(path, "rb") as f:
        data = f.read()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG"
    pos, idat, width = 8, b"", 0
    while pos < len(data):
        length, kind = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + length]
        if kind == b"IHDR":
            width, height, depth, color, _, _, interlace = struct.unpack(">IIBBBBB", body)
            assert depth == 8 and color in (2, 6) and interlace == 0, (depth, color, interlace)
            channels = 3 if color == 2 else 4
        elif kind == b"IDAT":
            idat += body
        pos += 12 + length
    raw = zlib.decompress(idat)
    stride = width * channels
    rows, prev = [], bytearray(stride)
    for y in range(height):
        kind, line = raw[y * (stride + 1)], bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
        for i in range(stride):  # the PNG filters, undone
            a = line[i - channels] if i >= channels else 0
            b, c = prev[i], prev[i - channels] if i >= channels else 0
            if kind == 1:
                line[i] = (line[i] + a) & 255
            elif kind == 2:
                line[i] = (line[i] + b) & 255
            elif kind == 3:
                line[i] = (line[i] + (a + b) // 2) & 255
            elif kind == 4:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                line[i] = (line[i] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
        rows.append([tuple(line[x * channels:x * channels + 3]) for x in range(width)])
        prev = line
    return width, height, rows


def count(rows, rgb, tol=12):
    return sum(1 for row in rows for p in row if all(abs(p[i] - rgb[i]) <= tol for i in range(3)))


def longest_dark_runs(rows):
    """The longest run of near-black pixels in any row, and in any column."""
    dark = [[max(p) < 100 for p in row] for row in rows]

    def longest(lines):
        best = 0
        for line in lines:
            run = 0
            for d in line:
                run = run + 1 if d else 0
                best = max(best, run)
        return best
    return longest(dark), longest(zip(*dark))


@unittest.skipUnless(GYRO_EVAL and os.access(GYRO_EVAL, os.X_OK), "GYRO_EVAL is not an executable gyro-eval")
class Figures(unittest.TestCase):
    def setUp(self):
        self.dir = tempfile.TemporaryDirectory()
        self.addCleanup(self.dir.cleanup)

    def render(self, svg):
        png = svg[:-4] + ".png"
        subprocess.run(["rsvg-convert", "-o", png, svg], check=True, timeout=60)
        with open(svg) as f:
            text = f.read()
        width, height, rows = read_png(png)
        m = re.search(r'<svg [^>]*width="(\d+)" height="(\d+)"', text)
        self.assertEqual((width, height), (int(m.group(1)), int(m.group(2))))
        return text, width, height, rows

    def test_rmse_against_t_has_log_axes_and_a_line_per_method(self):
        svg = os.path.join(self.dir.name, "rmse.svg")
        subprocess.run([GYRO_EVAL, "--sim", "6", "--sim-seconds", "75", "--prior-boots", "3", "--methods", "mean,median,kalman",
                        "--windows", "0.5,1,2,5,10", "--plot", svg], check=True, timeout=300,
                       stdout=subprocess.DEVNULL)
        text, width, height, rows = self.render(svg)
        # Log axes: the decades and their 2 and 5 as x tick labels.
        xticks = re.findall(r'class="xtick"[^>]*>([^<]+)<', text)
        self.assertTrue({"0.5", "1", "2", "5", "10"} <= set(xticks), xticks)
        self.assertGreaterEqual(len(re.findall(r'class="ytick"', text)), 4)
        self.assertIn("calibration window T [s]", text)
        self.assertIn("bias RMSE [mrad/s]", text)
        # The frames are the axes: long black lines across and down the picture.
        across, down = longest_dark_runs(rows)
        self.assertGreater(across, width * 0.5)
        self.assertGreater(down, height * 0.3)
        # One line per method, in its colour, and none for a method not asked for.
        for method in ("mean", "median", "kalman"):
            self.assertGreater(count(rows, COLORS[method]), 150, method)
        self.assertLess(count(rows, COLORS["huber"]), 10)
        self.assertEqual(len(re.findall(r'class="series"', text)), 6)  # RMSE and drift panels

    def test_convergence_shows_bias_sigma_and_the_still_spans(self):
        svg = os.path.join(self.dir.name, "conv.svg")
        recording = os.path.join(SOURCE_DIR, "tests", "replay", "still-move-still.csv")
        subprocess.run([GYRO_EVAL, "--convergence", svg, recording], check=True, timeout=120)
        text, width, height, rows = self.render(svg)
        self.assertEqual(len(re.findall(r'class="frame"', text)), 3)  # x, y and z
        self.assertEqual(len(re.findall(r'class="band"', text)), 3)   # +/- sigma
        self.assertGreaterEqual(len(re.findall(r'class="shade"', text)), 6)  # two still spans, each panel
        self.assertGreater(count(rows, SHADE, tol=2), width * height * 0.05)
        for axis_color in (COLORS["kalman"], COLORS["huber"], COLORS["mean"]):  # x red, y green, z blue
            self.assertGreater(count(rows, axis_color), 150)

    def test_a_figure_that_is_not_svg_is_refused(self):
        out = subprocess.run([GYRO_EVAL, "--sim", "1", "--plot", os.path.join(self.dir.name, "x.png")],
                             capture_output=True, text=True, timeout=60)
        self.assertEqual(out.returncode, 2)
        self.assertIn("figures are SVG", out.stderr)


if __name__ == "__main__":
    unittest.main()
