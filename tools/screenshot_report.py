#!/usr/bin/env python3
"""Render a `cgrender regress --html` page in headless Chromium: a PNG screenshot and the
page's DOM after load.

    python tools/screenshot_report.py report/index.html report.png
    python tools/screenshot_report.py report/index.html report.png --width 1400 --height 2400
    python tools/screenshot_report.py report/index.html report.png --check

Needs Debian's ``chromium`` (``apt-get install -y chromium``); ``--chromium PATH`` picks
another binary.  Chromium runs with ``--headless --no-sandbox`` (the sandbox refuses to
run as root in containers), a throw-away profile, no GPU and no network use (the page is
self-contained: images are data URIs).

Two runs:

1. ``--screenshot`` writes the PNG of the first ``--width x --height`` CSS pixels of the
   page (device scale 1, scrollbars hidden).
2. ``--dump-dom`` prints the DOM after the load event.  The report's load handler writes
   each image's decoded size into ``data-natural="WxH"`` (``0x0`` when an image failed
   to decode), so the DOM says whether every image loaded without a screenshot diff.

``--check`` (exit 1 on failure) verifies: the screenshot is not blank, the page's load
handler ran, and every ``<img>`` decoded to the size its file has.  The test
tests/test_regress.py::test_html_report_in_chromium runs this when /usr/bin/chromium
exists and skips otherwise (CI does not install Chromium).
"""
from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

DEFAULT_CHROMIUM = "/usr/bin/chromium"


def _chromium_args(binary: str, profile: str, width: int, height: int) -> list[str]:
    return [binary, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
            "--no-first-run", "--no-default-browser-check", "--disable-extensions",
            "--mute-audio", f"--user-data-dir={profile}", f"--window-size={width},{height}",
            "--force-device-scale-factor=1", "--virtual-time-budget=5000"]


def screenshot(page: Path, out: Path, width: int = 1280, height: int = 1600,
               chromium: str = DEFAULT_CHROMIUM, timeout: float = 120.0) -> str:
    """Write the screenshot of ``page`` to ``out``; return the DOM after load (text)."""
    url = page.resolve().as_uri()
    with tempfile.TemporaryDirectory(prefix="cgrender-chromium-") as profile:
        base = _chromium_args(chromium, profile, width, height)
        subprocess.run(base + [f"--screenshot={out.resolve()}", url], check=True,
                       capture_output=True, timeout=timeout)
        dom = subprocess.run(base + ["--dump-dom", url], check=True, capture_output=True,
                             text=True, timeout=timeout).stdout
    if not out.is_file():
        raise RuntimeError(f"chromium wrote no screenshot to {out}")
    return dom


def image_sizes(dom: str) -> list[tuple[str, str]]:
    """``(data-role, data-natural)`` of every ``<img>`` in the dumped DOM."""
    out = []
    for tag in re.findall(r"<img\b[^>]*>", dom):
        role = re.search(r'data-role="([^"]*)"', tag)
        nat = re.search(r'data-natural="([^"]*)"', tag)
        out.append((role.group(1) if role else "", nat.group(1) if nat else "missing"))
    return out


def check(page: Path, shot: Path, dom: str) -> list[str]:
    """Problems found (empty list: the page rendered and every image loaded)."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from cgrender.film import image_io

    problems = []
    rgb = image_io.read_image(shot).rgb
    if float(rgb.std()) < 0.02:
        problems.append(f"the screenshot looks blank (std {float(rgb.std()):.4f})")
    if 'data-loaded="1"' not in dom:
        problems.append("the page's load handler did not run")
    sizes = image_sizes(dom)
    if not sizes:
        problems.append("the page has no images")
    # expected sizes from the PNGs the page embeds (images/ beside it)
    files = sorted((page.parent / "images").glob("*.png"))
    expected = {f"{image_io.read_image(f).rgb.shape[1]}x{image_io.read_image(f).rgb.shape[0]}"
                for f in files}
    for role, natural in sizes:
        if natural in ("missing", "0x0") or natural not in expected:
            problems.append(f"image {role!r} did not load (natural size {natural})")
    return problems


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("page", type=Path, help="index.html of a cgrender regress --html report")
    ap.add_argument("out", type=Path, help="screenshot PNG to write")
    ap.add_argument("--width", type=int, default=1280)
    ap.add_argument("--height", type=int, default=1600)
    ap.add_argument("--chromium", default=shutil.which("chromium") or DEFAULT_CHROMIUM)
    ap.add_argument("--dom", type=Path, help="also save the DOM after load here")
    ap.add_argument("--check", action="store_true",
                    help="exit 1 unless the screenshot is not blank and every image loaded")
    args = ap.parse_args(argv)
    dom = screenshot(args.page, args.out, args.width, args.height, args.chromium)
    if args.dom:
        args.dom.write_text(dom)
    print(f"wrote {args.out}")
    for role, natural in image_sizes(dom):
        print(f"  img {role:<12} natural size {natural}")
    if args.check:
        problems = check(args.page, args.out, dom)
        for p in problems:
            print("FAIL", p)
        return 1 if problems else 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
