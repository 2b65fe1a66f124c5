"""Reports of a regression run (:mod:`cgrender.regress`): JUnit XML and an HTML page.

JUnit XML (the schema Jenkins, GitLab and GitHub test reporters read)::

    <testsuites name="cgrender regress" tests=N failures=F errors=0 time=S>
      <testsuite name=SUITE tests=N failures=F errors=0 skipped=0 time=S timestamp=ISO>
        <testcase name=SCENE classname="cgrender.regress.SUITE" time=S>
          <failure type="ImageMismatch|MissingReference" message="REASON; METRICS">
            details</failure>                      (only when the case failed)
          <system-out>METRICS</system-out>
        </testcase> ...

HTML: ``DIR/index.html``, one self-contained page (every image embedded as a PNG data
URI, no external files, scripts or fonts); the PNGs it embeds are also left in
``DIR/images/``.  Per scene: reference, new render and diff heat map side by side at
their pixel size, the metrics, the tolerance and the reason of a failure; failing scenes
first.  EXR images are shown clipped to [0, 1] and sRGB-encoded, as ``compare`` sees them
against a PNG.  A two-line script records each image's decoded size in a
``data-natural="WxH"`` attribute on load (tools/screenshot_report.py reads it back with
headless Chromium); the page does not need it to display.
"""
from __future__ import annotations

import base64
import datetime as _dt
import html
import socket
import xml.etree.ElementTree as ET
from pathlib import Path

from .core.atomic import write_atomic
from .film import image_io
from .regress import MISSING, CaseResult, format_metrics


def _ordered(results: list[CaseResult]) -> list[CaseResult]:
    """Failures first, each group in suite order."""
    return [r for r in results if not r.passed] + [r for r in results if r.passed]


def _message(r: CaseResult) -> str:
    metrics = format_metrics(r.metrics, r.case.tolerance)
    text = f"{r.reason}; {metrics}" if r.reason else metrics
    return text + ("; reference updated" if r.updated else "")


# ---------------------------------------------------------------- JUnit

def junit_xml(suite_name: str, results: list[CaseResult], seconds: float) -> bytes:
    """The JUnit XML document (UTF-8 bytes) of a run; see the module docstring."""
    failures = sum(not r.passed for r in results)
    attrs = {"tests": str(len(results)), "failures": str(failures), "errors": "0",
             "time": f"{seconds:.3f}"}
    root = ET.Element("testsuites", {"name": "cgrender regress", **attrs})
    ts = ET.SubElement(root, "testsuite", {
        "name": suite_name, **attrs, "skipped": "0",
        "timestamp": _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0).isoformat(),
        "hostname": socket.gethostname()})
    for r in results:
        tc = ET.SubElement(ts, "testcase", {"name": r.case.name,
                                            "classname": f"cgrender.regress.{suite_name}",
                                            "time": f"{r.seconds:.3f}"})
        if not r.passed:
            f = ET.SubElement(tc, "failure", {
                "type": "MissingReference" if r.status == MISSING else "ImageMismatch",
                "message": _message(r)})
            f.text = (f"scene {r.case.scene}\nbackend {r.case.backend}\n"
                      f"reference {r.case.reference}\nnew render {r.new}\n"
                      f"tolerance {r.case.tolerance}\n")
        out = ET.SubElement(tc, "system-out")
        out.text = _message(r)
    ET.indent(root)
    return ET.tostring(root, encoding="utf-8", xml_declaration=True) + b"\n"


def write_junit(path, suite_name: str, results: list[CaseResult], seconds: float) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(path, junit_xml(suite_name, results, seconds))
    return path


# ---------------------------------------------------------------- HTML

_CSS = """
body { font: 14px/1.4 system-ui, sans-serif; margin: 16px; background: #f4f4f4; color: #222; }
h1 { font-size: 20px; margin: 0 0 8px; }
.summary { margin: 0 0 16px; }
section { background: #fff; border-left: 6px solid #2a7; padding: 8px 12px; margin: 0 0 14px; }
section.fail { border-left-color: #c22; }
h2 { font-size: 16px; margin: 0 0 6px; }
.badge { display: inline-block; padding: 0 6px; border-radius: 3px; color: #fff;
         background: #2a7; font-size: 12px; margin-right: 6px; }
.fail .badge { background: #c22; }
.images { display: flex; gap: 12px; flex-wrap: wrap; align-items: flex-start; }
figure { margin: 0; }
figcaption { font-size: 12px; color: #555; }
img { display: block; image-rendering: pixelated; border: 1px solid #ccc; }
.none { display: flex; align-items: center; justify-content: center; border: 1px dashed #c22;
        color: #c22; font-size: 12px; }
table { border-collapse: collapse; margin: 6px 0; font-size: 13px; }
td { padding: 1px 10px 1px 0; }
.reason { color: #c22; }
"""

_SCRIPT = ("window.addEventListener('load', function () { document.querySelectorAll('img')"
           ".forEach(function (i) { i.setAttribute('data-natural', i.naturalWidth + 'x' + "
           "i.naturalHeight); }); document.body.setAttribute('data-loaded', '1'); });")


def _display_png(src: Path, dst: Path) -> Path:
    """``src`` as a PNG a browser shows: copied if PNG, EXR clipped and sRGB-encoded."""
    if src.suffix.lower() == ".png":
        if src.resolve() != dst.resolve():
            write_atomic(dst, src.read_bytes())
    else:
        image_io.write_png(dst, image_io.read_image(src).rgb.clip(0.0, 1.0))
    return dst


def _data_uri(path: Path) -> str:
    return "data:image/png;base64," + base64.b64encode(path.read_bytes()).decode("ascii")


def _figure(label: str, png: Path | None, w: int, h: int, alt: str) -> str:
    if png is None:
        return (f'<figure><div class="none" style="width:{w}px;height:{h}px">{html.escape(alt)}'
                f'</div><figcaption>{html.escape(label)}</figcaption></figure>')
    return (f'<figure><img src="{_data_uri(png)}" width="{w}" height="{h}" '
            f'alt="{html.escape(alt)}" data-role="{html.escape(label)}">'
            f'<figcaption>{html.escape(label)}</figcaption></figure>')


def write_html(folder, suite_name: str, results: list[CaseResult], seconds: float,
               scale: int | None = None) -> Path:
    """Write ``folder/index.html`` (and ``folder/images/*.png``); returns the page's path.

    scale: CSS magnification of the images (default: 2 for images under 200 px wide,
    else 1), drawn with ``image-rendering: pixelated`` so pixels stay visible.
    """
    folder = Path(folder)
    images = folder / "images"
    images.mkdir(parents=True, exist_ok=True)
    failures = sum(not r.passed for r in results)
    parts = [f"<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
             f"<title>cgrender regress: {html.escape(suite_name)}</title>"
             f"<style>{_CSS}</style><script>{_SCRIPT}</script></head><body>",
             f"<h1>cgrender regress: {html.escape(suite_name)}</h1>",
             f'<p class="summary">{len(results) - failures} passed, {failures} failed, '
             f"{len(results)} scenes, {seconds:.2f} s</p>"]
    for r in _ordered(results):
        c = r.case
        new_png = _display_png(r.new, images / f"{c.name}.new.png")
        new_img = image_io.read_image(new_png).rgb
        h, w = new_img.shape[:2]
        k = scale or (2 if w < 200 else 1)
        ref = r.old_reference
        ref_png = _display_png(ref, images / f"{c.name}.ref.png") if ref is not None else None
        diff_png = None
        if r.diff is not None:
            diff_png = images / f"{c.name}.diff.png"
            if r.diff.resolve() != diff_png.resolve():
                write_atomic(diff_png, r.diff.read_bytes())
        rh, rw = (image_io.read_image(ref_png).rgb.shape[:2] if ref_png else (h, w))
        status = "PASS" if r.passed else ("MISSING" if r.status == MISSING else "FAIL")
        if r.updated:
            status += " (reference updated)"
        tol = ", ".join(f"{key} {val:g}" for key, val in c.tolerance.items()) or "identical"
        rows = [("scene", str(c.scene)), ("backend", c.backend),
                ("options", ", ".join(f"{k}={v}" for k, v in c.options.items()) or "none"),
                ("metrics", format_metrics(r.metrics, c.tolerance)), ("tolerance", tol),
                ("render time", f"{r.seconds:.2f} s")]
        table = "".join(f"<tr><td>{html.escape(a)}</td><td>{html.escape(b)}</td></tr>"
                        for a, b in rows)
        reason = f'<p class="reason">{html.escape(r.reason)}</p>' if r.reason else ""
        parts.append(
            f'<section class="{"pass" if r.passed else "fail"}" id="{html.escape(c.name)}" '
            f'data-status="{r.status}"><h2><span class="badge">{status}</span>'
            f"{html.escape(c.name)}</h2>{reason}<table>{table}</table><div class=\"images\">"
            + _figure("reference", ref_png, rw * k, rh * k, "no reference image")
            + _figure("new render", new_png, w * k, h * k, "new render")
            + _figure("difference", diff_png, w * k, h * k, "not compared")
            + "</div></section>")
    parts.append("</body></html>\n")
    page = folder / "index.html"
    write_atomic(page, "".join(parts).encode("utf-8"))
    return page
