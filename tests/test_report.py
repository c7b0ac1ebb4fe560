"""dlcc report: one self-contained HTML page per output folder, of every kind of folder; its
sections, its embedded figures (real PNGs), no reference outside the page, and the page as a
real browser (headless chromium) draws it."""

from __future__ import annotations

import base64
import io
import json
import shutil
import subprocess
import textwrap
import tomllib
from html.parser import HTMLParser
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from dlcc.cli import main
from dlcc.io import output
from dlcc.io.output import MANIFEST
from dlcc.report import KINDS, REPORT, report_html, write_report

FAST_CAPACITY = ["--set", "capacity.resolution_kg=0.01", "--set", "capacity.step_kg=0.2"]
SECTIONS = ("verdict", "numbers", "assumptions", "scenario", "figures")


class Page(HTMLParser):
    """The parts of an HTML page a report test reads: tags, their attributes, element ids,
    the text under each id'd element, image sources and style text."""

    def __init__(self, text: str):
        super().__init__()
        self.tags: list[tuple[str, dict]] = []
        self.ids: list[str] = []
        self.text_by_id: dict[str, str] = {}
        self.images: list[dict] = []
        self.style = ""
        self._open: list[tuple[str, str | None]] = []
        self._in_style = False
        self.feed(text)
        self.close()

    def handle_starttag(self, tag, attrs):
        attributes = dict(attrs)
        self.tags.append((tag, attributes))
        if tag == "img":
            self.images.append(attributes)
        if "id" in attributes:
            self.ids.append(attributes["id"])
            self.text_by_id.setdefault(attributes["id"], "")
        self._in_style = tag == "style"
        if tag not in ("img", "meta", "br", "hr", "link"):
            self._open.append((tag, attributes.get("id")))

    def handle_endtag(self, tag):
        while self._open:
            name, _ = self._open.pop()
            if name == tag:
                break
        self._in_style = False

    def handle_data(self, data):
        if self._in_style:
            self.style += data
        for _, element_id in self._open:
            if element_id is not None:
                self.text_by_id[element_id] += data


def images_of(page: Page) -> list[bytes]:
    """Every embedded image decoded from its data: URL (PNG only)."""
    found = []
    for attributes in page.images:
        source = attributes["src"]
        prefix = "data:image/png;base64,"
        assert source.startswith(prefix), source[:60]
        found.append(base64.b64decode(source[len(prefix):], validate=True))
    return found


def check_png(data: bytes) -> tuple[int, int]:
    """A PNG of nonzero size that matplotlib reads; its (height, width) in pixels."""
    import matplotlib.image

    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    pixels = matplotlib.image.imread(io.BytesIO(data), format="png")
    assert pixels.shape[0] > 50 and pixels.shape[1] > 50
    assert np.ptp(pixels[..., :3]) > 0.2  # a drawing, not a blank canvas
    return pixels.shape[:2]


REFERENCE_ATTRIBUTES = ("src", "href", "action", "data", "poster", "srcset", "background",
                        "formaction", "cite", "longdesc", "manifest")


def external_references(page: Page) -> list[str]:
    """Every reference of the page to something outside it (an attribute naming a URL or a
    file, a CSS url() or @import, a script or stylesheet link)."""
    found = []
    for tag, attributes in page.tags:
        if tag in ("script", "link", "iframe", "object", "embed", "base"):
            found.append(f"<{tag}>")
        for name in REFERENCE_ATTRIBUTES:
            value = attributes.get(name)
            if value is not None and not value.startswith(("data:", "#")):
                found.append(f"{tag} {name}={value[:80]}")
        style = attributes.get("style") or ""
        if "url(" in style:
            found.append(f"{tag} style {style[:80]}")
    if "url(" in page.style or "@import" in page.style:
        found.append("<style> with url() or @import")
    return found


def cheap_study(folder: Path) -> Path:
    path = folder / "study.toml"
    path.write_text(textwrap.dedent("""
        name = "grid"
        scenario = "twolink-ptp"
        type = "grid"
        compute = "capacity"
        [set]
        "capacity.resolution_kg" = 0.01
        "capacity.step_kg" = 0.2
        [[parameters]]
        name = "motion duration"
        path = "trajectory.duration"
        values = [1.5, 2.5]
        [[parameters]]
        path = "controller.natural_frequency"
        values = [10.0, 20.0]
        """))
    return path


def twolink_run(folder: Path) -> Path:
    run = folder / "run"
    assert main(["simulate", "twolink-ptp", "--no-plots", "--out", str(run)]) == 0
    table = np.loadtxt(run / "timeseries.csv", delimiter=",", skiprows=1)
    output.write_joint_log(folder / "measured.csv", table[:, 0], table[:, 1:3] + 1e-4)
    return run


COMMANDS = {  # one cheap command per kind of folder ({tmp}: the folder of the fixtures)
    "simulate": ["simulate", "twolink-ptp", "--set", "controller.natural_frequency=12"],
    "capacity": ["capacity", "twolink-ptp", *FAST_CAPACITY],
    "tradeoff": ["tradeoff", "twolink-ptp", *FAST_CAPACITY, "--set",
                 "tradeoff.natural_frequency=[10, 15]", "--set", "tradeoff.damping_ratio=[1]"],
    "study": ["study", "{tmp}/study.toml"],
    "threshold": ["threshold", "twolink-ptp", "--path", "trajectory.duration", "--low", "0.5",
                  "--high", "3", "--payload-kg", "0.02", "--tolerance", "0.2"],
    "motor-sizing": ["motor-sizing", "twolink-ptp", "--target-kg", "0.1", *FAST_CAPACITY],
    "compare": ["compare", "{tmp}/run", "{tmp}/measured.csv"],
    "controllers": ["controllers", "twolink-ptp", "--laws", "fl,pid-fl", *FAST_CAPACITY],
    "optimal-capacity": ["optimal-capacity", "twolink-ptp", "--intervals", "6",
                         "--refinements", "0"],
}
WITHOUT_FIGURES = {"threshold", "compare"}  # written with --no-plots: the report draws them


@pytest.fixture(scope="module")
def folders(tmp_path_factory) -> dict[str, Path]:
    """A folder of every kind, written by its command."""
    base = tmp_path_factory.mktemp("kinds")
    cheap_study(base)
    twolink_run(base)
    made = {}
    for kind, argv in COMMANDS.items():
        out = base / kind
        argv = [arg.replace("{tmp}", str(base)) for arg in argv]
        extra = ["--no-plots"] if kind in WITHOUT_FIGURES else []
        assert main([*argv, *extra, "--out", str(out)]) == 0, kind
        made[kind] = out
    return made


def test_every_kind_of_folder_is_covered():
    assert set(COMMANDS) == {kind.command for kind in KINDS}


@pytest.mark.parametrize("kind", list(COMMANDS))
@pytest.mark.slow
def test_report_of_every_kind_has_its_sections_figures_and_nothing_external(kind, folders):
    folder = folders[kind]
    pngs = sorted(folder.glob("*.png"))
    assert main(["report", str(folder)]) == 0
    text = (folder / REPORT).read_text(encoding="utf-8")
    page = Page(text)
    assert set(SECTIONS) <= set(page.ids), page.ids
    for section in SECTIONS:
        assert page.text_by_id[section].strip(), section
    assert external_references(page) == []
    assert "http://" not in " ".join(v or "" for _, a in page.tags for v in a.values())
    images = images_of(page)
    if kind in WITHOUT_FIGURES:
        assert not pngs and images  # drawn for the report from the results
        assert "drawn for this report" in page.text_by_id["figures"]
    else:
        assert len(images) == len(pngs) and pngs
        assert images == [p.read_bytes() for p in pngs]  # the folder's own figures, in order
    for data in images:
        check_png(data)
    # the manifest lists the report beside the results
    assert REPORT in json.loads((folder / MANIFEST).read_text())["files"]


def robot_source(name: str) -> str:
    """The bundled robot file's "source" note, read from the TOML directly."""
    with resources.as_file(resources.files("dlcc.robots") / f"{name}.toml") as path:
        return tomllib.loads(path.read_text())["source"]


def test_simulate_report_states_verdict_numbers_provenance_and_overrides(folders):
    folder = folders["simulate"]
    summary = json.loads((folder / "summary.json").read_text())
    page = Page(report_html(folder))
    verdict = page.text_by_id["verdict"]
    passes = summary["within_error_bound"] and summary["within_torque_bound"]
    assert verdict.startswith("PASS" if passes else "FAIL")
    numbers = page.text_by_id["numbers"]
    assert f"{1e3 * summary['max_error_m']:.4g} mm" in numbers
    assert f"{summary['max_torque_ratio']:.4g}" in numbers
    assert f"joint {summary['max_torque_ratio_joint']} " in numbers  # 1-based, as stored
    assert robot_source("twolink") in page.text_by_id["assumptions"]
    scenario = page.text_by_id["scenario"]
    assert "controller.natural_frequency" in scenario and "12" in scenario
    assert 'name = "twolink-ptp"' in scenario  # the scenario file itself


def test_capacity_report_verdict_is_the_searched_dlcc(folders):
    folder = folders["capacity"]
    record = json.loads((folder / "capacity.json").read_text())
    page = Page(report_html(folder))
    verdict = page.text_by_id["verdict"]
    assert f"DLCC = {record['dlcc_kg']:.4g} kg" in verdict
    assert "capacity.resolution_kg" in page.text_by_id["scenario"]


def test_motor_sizing_report_names_joints_from_one(folders):
    page = Page(report_html(folders["motor-sizing"]))
    numbers = page.text_by_id["numbers"]
    assert "joint 1 alone" in numbers and "joint 2 alone" in numbers
    assert "joint 0" not in numbers


def test_motor_sizing_figure_names_joints_from_one(folders):
    from dlcc import plots
    from dlcc.analysis.sizing import MotorSizing

    result = MotorSizing.load(folders["motor-sizing"])
    figure = plots.motor_sizing_figure(result)
    try:
        figure.canvas.draw()
        for ax in figure.axes[:2]:
            assert [t.get_text() for t in ax.get_xticklabels()] == [
                f"joint {j}" for j in range(1, len(result.per_joint) + 1)]
    finally:
        plots.close(figure)


def test_optimal_torque_panels_are_the_share_of_the_bounds(folders):
    from dlcc import plots
    from dlcc.analysis.optimal import OptimalResult

    best = OptimalResult.load(folders["optimal-capacity"]).best
    figure = plots.optimal_torques(OptimalResult.load(folders["optimal-capacity"]))
    try:
        for j, ax in enumerate(figure.axes[:best.u.shape[1]]):
            line = ax.get_lines()[0]
            u, lo, hi = best.u[:, j], best.u_min[:, j], best.u_max[:, j]
            expected = max(abs(v) / (h if v >= 0 else -lo_)
                           for v, lo_, h in zip(u, lo, hi, strict=True))
            np.testing.assert_allclose(np.abs(line.get_ydata()).max(), expected, rtol=1e-12)
            assert ax.get_ylabel() == f"joint {j + 1}: U / available"
    finally:
        plots.close(figure)


def test_flags_an_approximation_the_result_records(folders, tmp_path):
    folder = tmp_path / "capacity"
    shutil.copytree(folders["capacity"], folder)
    record = json.loads((folder / "capacity.json").read_text())
    record["motors_approximated"] = "motors from the URDF's effort and velocity limits"
    record["robot_notes"] = {"motors_approximated_from_limits": True, "tip_approximated": False}
    (folder / "capacity.json").write_text(json.dumps(record))
    assumptions = Page(report_html(folder)).text_by_id["assumptions"]
    assert "motors from the URDF's effort and velocity limits" in assumptions
    assert "motors approximated from limits" in assumptions  # a flag: its name
    assert "tip approximated" not in assumptions  # a flag that is not set


@pytest.mark.slow
def test_an_experiment_folder_reports_each_of_its_parts(tmp_path):
    out = tmp_path / "experiment"
    assert main(["experiment", "paper-experiment", "--until", "0.5", "--no-plots",
                 "--out", str(out)]) == 0
    page = Page(report_html(out))
    parts = [a.get("data-kind") for tag, a in page.tags if tag == "section" and "part" in
             (a.get("class") or "")]
    assert sorted(parts) == ["compare", "simulate", "simulate"]
    assert len(page.ids) == len(set(page.ids))  # ids unique on the page
    for i in range(1, 4):
        assert {f"{section}-{i}" for section in SECTIONS} <= set(page.ids)
    for data in images_of(page):
        check_png(data)


def test_report_of_a_folder_without_results_is_an_input_error(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    assert main(["report", str(tmp_path / "empty")]) == 2
    err = capsys.readouterr().err
    assert "DIR" in err and "empty" in err and "Traceback" not in err
    assert main(["report", str(tmp_path / "missing")]) == 2


def test_report_elsewhere_leaves_the_folder_as_it_was(folders, tmp_path):
    folder = folders["capacity"]
    before = {p.name: p.read_bytes() for p in folder.iterdir() if p.name != REPORT}
    path = write_report(folder, tmp_path / "elsewhere.html")
    assert path.is_file()
    assert {p.name: p.read_bytes() for p in folder.iterdir() if p.name != REPORT} == before


CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (Debian: apt-get "
                    "install -y chromium; .ci/run installs it where missing)")
@pytest.mark.slow
def test_a_headless_browser_draws_the_report(folders, tmp_path):
    from PIL import Image

    folder = folders["capacity"]
    report = write_report(folder)
    shot = tmp_path / "report.png"
    profile = tmp_path / "profile"
    profile.mkdir()
    command = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
               "--no-first-run", "--disable-background-networking",
               "--disable-component-update", "--disable-sync", f"--user-data-dir={profile}",
               f"--screenshot={shot}", "--window-size=1200,2000", report.resolve().as_uri()]
    subprocess.run(command, check=True, capture_output=True, timeout=180, cwd=tmp_path)
    image = Image.open(shot).convert("RGB")
    assert image.size == (1200, 2000)
    pixels = np.asarray(image).reshape(-1, 3)
    colours = np.unique(pixels, axis=0)
    assert len(colours) > 50  # text, the verdict box, the figures
    white = np.all(pixels >= 250, axis=1).mean()
    assert white < 0.97
    # the verdict's green box is drawn (CSS #dff3df), so the page's styles applied
    assert np.any(np.all(np.abs(pixels.astype(int) - [0xdf, 0xf3, 0xdf]) <= 3, axis=1))


def test_report_out_must_be_html(folders, tmp_path, capsys):
    assert main(["report", str(folders["capacity"]), "--out", str(tmp_path / "r.pdf")]) == 2
    assert "--out" in capsys.readouterr().err
    assert not (tmp_path / "r.pdf").exists()
