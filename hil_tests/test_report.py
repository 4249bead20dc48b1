"""`aea report RUN_DIR`: one self-contained report.html for any run directory.

On a simulate directory (`aea simulate --report`), a lock-step and a short real-time run
(`aea run` writes its report at the end), and a fault campaign directory (a real-time run
with the `fault_campaign.json` that `campaign.write_table` leaves in it; these two are
marked `realtime`): the page is one
file, refers to nothing outside itself (no http:, every src= a data: URI), shows every
key of that summary.json with the unit docs/summary.md gives it, and every picture
decodes as a PNG (checked here with the standard library: chunk CRCs, zlib, scanline
length). Bad input: one line on stderr and exit 2.
"""

from __future__ import annotations

import html.parser
import json
import pathlib
import struct
import subprocess
import zlib

import pytest

import campaign
from test_summary_doc import documented, paths

REPO = pathlib.Path(__file__).resolve().parent.parent
TRIM = ["--init", "trim"]


def png_size(data: bytes) -> tuple[int, int]:
    """Decodes a PNG far enough to know it is one: the signature, every chunk's CRC, the
    image data inflated to exactly height scanlines of width pixels; returns (w, h)."""
    assert data[:8] == b"\x89PNG\r\n\x1a\n", "PNG signature"
    pos, idat, ihdr, end = 8, b"", None, False
    while pos < len(data):
        (n,) = struct.unpack(">I", data[pos:pos + 4])
        kind, body = data[pos + 4:pos + 8], data[pos + 8:pos + 8 + n]
        (crc,) = struct.unpack(">I", data[pos + 8 + n:pos + 12 + n])
        assert zlib.crc32(kind + body) == crc, f"CRC of {kind}"
        if kind == b"IHDR":
            ihdr = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat += body
        elif kind == b"IEND":
            end = True
        pos += 12 + n
    assert ihdr and end, "IHDR and IEND"
    w, h, depth, colour = ihdr[:4]
    channels = {0: 1, 2: 3, 3: 1, 4: 2, 6: 4}[colour]
    stride = 1 + (w * channels * depth + 7) // 8
    assert len(zlib.decompress(idat)) == h * stride, "scanlines"
    return w, h


class Page(html.parser.HTMLParser):
    """The page's keys (data-key -> data-unit and the text of the unit cell) and sources."""

    def __init__(self):
        super().__init__()
        self.units: dict[str, str] = {}
        self.shown_unit: dict[str, str] = {}
        self.srcs: list[str] = []
        self.hrefs: list[str] = []
        self._row: str | None = None
        self._cells = 0
        self._in_unit = False
        self._th: str | None = None

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if "src" in a:
            self.srcs.append(a["src"])
        if "href" in a:
            self.hrefs.append(a["href"])
        if "data-key" in a:
            self.units[a["data-key"]] = a["data-unit"]
            if tag == "tr":
                self._row, self._cells = a["data-key"], 0
            else:  # a list's column header: "field [unit]"
                self._th = a["data-key"]
                self.shown_unit[self._th] = ""
        elif tag == "tr":
            self._row = None
        if tag == "td" and self._row is not None:
            self._cells += 1
            self._in_unit = self._cells == 3 and a.get("class") == "u"
            if self._in_unit:
                self.shown_unit[self._row] = ""

    def handle_endtag(self, tag):
        if tag == "td":
            self._in_unit = False
        if tag == "th":
            self._th = None

    def handle_data(self, data):
        if self._in_unit:
            self.shown_unit[self._row] += data
        elif self._th is not None:
            self.shown_unit[self._th] += data


def report(aea_bin, d: pathlib.Path, *extra: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(aea_bin), "report", str(d), *extra], capture_output=True, text=True,
                          timeout=120, cwd=REPO)


def check_page(d: pathlib.Path, want_pngs: int) -> str:
    page = (d / "report.html").read_text()
    assert [p.name for p in d.glob("*.html")] == ["report.html"], "one page"
    assert "http:" not in page and "https:" not in page
    assert "<link" not in page and "<script" not in page
    p = Page()
    p.feed(page)
    assert p.hrefs == []
    assert len(p.srcs) == want_pngs, [s[:30] for s in p.srcs]
    for src in p.srcs:
        assert src.startswith("data:image/png;base64,"), src[:60]
        import base64

        w, h = png_size(base64.b64decode(src.split(",", 1)[1], validate=True))
        assert w >= 800 and h >= 400, (w, h)
    doc = documented()
    unit_of = {k: row.split("|")[2].strip() for k, row in doc.items()}
    keys: set[str] = set()
    paths(json.loads((d / "summary.json").read_text()), "", doc, keys)
    assert len(keys) > 60
    for k in sorted(keys):
        assert k in unit_of, f"{k} not in docs/summary.md"
        assert p.units.get(k) == unit_of[k], f"{k}: unit {p.units.get(k)!r} on the page, {unit_of[k]!r} in the doc"
        shown = p.shown_unit.get(k, "")
        assert shown == unit_of[k] or shown.endswith(f"[{unit_of[k]}]"), f"{k}: shows {shown!r}"
    return page


@pytest.fixture(scope="module")
def dirs(aea_bin, tmp_path_factory):
    out = {}
    d = tmp_path_factory.mktemp("simulate")
    r = subprocess.run([str(aea_bin), "simulate", *TRIM, "--until", "165", "--report", "--out", str(d)],
                       capture_output=True, text=True, timeout=300, cwd=REPO)
    assert r.returncode == 0, r.stderr[-2000:]
    assert f"report {d / 'report.html'}" in r.stdout
    out["simulate"] = d
    d = tmp_path_factory.mktemp("lockstep")
    r = subprocess.run([str(aea_bin), "run", *TRIM, "--until", "155", "--out", str(d)],
                       capture_output=True, text=True, timeout=300, cwd=REPO)
    assert r.returncode == 0, r.stderr[-2000:]
    out["lockstep"] = d
    return out


@pytest.fixture(scope="module")
def rt_dir(aea_bin, tmp_path_factory):
    """3 s of real time under the normal scheduler (the report, not the timing, is tested)."""
    d = tmp_path_factory.mktemp("realtime")
    r = subprocess.run([str(aea_bin), "run", "--mode", "realtime", *TRIM, "--until", "153", "--rt-priority", "0",
                        "--out", str(d)], capture_output=True, text=True, timeout=300, cwd=REPO)
    assert r.returncode == 0, r.stderr[-2000:]
    return d


def test_simulate_report(dirs, aea_bin):
    d = dirs["simulate"]
    page = check_page(d, want_pngs=2)
    assert "No real-time figures: a simulate run" in page
    # aea report again (as a person would, later): the same page from the same files
    before = (d / "report.html").read_bytes()
    r = report(aea_bin, d)
    assert r.returncode == 0 and r.stdout.strip() == f"aea report: {d / 'report.html'}", r
    assert (d / "report.html").read_bytes() == before


def test_lockstep_run_writes_its_report(dirs):
    check_page(dirs["lockstep"], want_pngs=2)


@pytest.mark.realtime
def test_realtime_run_report_has_timing(rt_dir):
    d = rt_dir
    page = check_page(d, want_pngs=3)
    assert (d / "timing.png").stat().st_size > 10_000
    t = json.loads((d / "summary.json").read_text())["timing"]
    assert f"<td>{t['frames']}</td>" in page  # timing.frames as the summary has it


@pytest.mark.realtime
def test_campaign_directory_report(rt_dir, aea_bin, tmp_path):
    """A campaign directory as campaign.write_table leaves it: a real-time run's directory
    with its part of the table; the report shows the table and the pass count."""
    import shutil

    d = tmp_path / "campaign_rig"
    shutil.copytree(rt_dir, d)
    (d / "report.html").unlink()
    rec = {"codes": {"run": 0}, "node_exits": [], "hub_frames": 10, "can_log_lines": 10, "recorded": 10,
           "tap_drops": 0, "client_drops": 0, "faults": {}, "run_dir": str(d)}
    base = campaign.Result("baseline", "no fault, 2.0 s", injected=0.0, detect_by="-", passed=True)
    fail = campaign.Result("gen_fail", "generator failed for 1.0 s", injected=2.0, detected=2.2, recovered=3.4,
                           fault_end=3.0, detect_by="EMS_Status.DegradedGen", errors=["not recovered in time"])
    campaign.write_table({"run_a_test_report": ([base, fail], rec)}, stem="test_report_campaign", aea_bin=aea_bin)
    part = json.loads((d / "fault_campaign.json").read_text())
    assert list(part) == ["run_a_test_report"]
    page = check_page(d, want_pngs=3)  # write_table ran aea report on it
    assert "<b>Fault campaign: 1 of 2 cases passed</b>" in page
    assert "<code>gen_fail</code>" in page and "FAIL</span>: not recovered in time" in page
    assert "<td>200</td>" in page and "<td>1000</td>" in page and "<td>400</td>" in page  # detect, fault, recover ms


def test_bad_input_is_one_line_and_exit_2(aea_bin, dirs, tmp_path):
    r = report(aea_bin, tmp_path / "nowhere")
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "summary.json" in r.stderr, r
    import shutil

    d = tmp_path / "broken"
    shutil.copytree(dirs["lockstep"], d)
    (d / "trace.csv").write_text("t_s,total_power_kw\n150.0,eleven\n")
    r = report(aea_bin, d)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "trace.csv: line 2" in r.stderr, r
    (d / "trace.csv").unlink()
    r = report(aea_bin, d)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "trace.csv" in r.stderr, r
    (d / "summary.json").write_text("{}")
    r = report(aea_bin, d)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "summary.json" in r.stderr, r
