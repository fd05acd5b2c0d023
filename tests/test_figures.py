"""The figures at the size they are saved (issue 25): every title and label inside the figure, the
suptitle clear of the axes; run.png's lateness against the deadline the scheduler awaited (its own
figures come back), lines broken at readback gaps; the analyze figure's analysed window and integer
cycles; fig6's dense model curve meeting a model point at every measured gait."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import matplotlib
import numpy as np
import pytest
from simulated import runs_on_a_simulated_clock
from test_campaign import run_campaign, take_for, write_plan
from test_tracking_metrics import synthetic_take

from gaitrun.cli import main
from gaitrun.gaits.mechanics.predict import predict
from gaitrun.robots import load_robot
from gaitrun.runner.run_plot import gait_duration_s, lateness_ms, load_run, run_figure
from gaitrun.tracking.campaign_analysis import AnalysisOptions, analyze_campaign
from gaitrun.tracking.campaign_plan import read_index
from gaitrun.tracking.cycles import analyze
from gaitrun.tracking.motive import parse_take
from gaitrun.tracking.plots import analysis_figure, campaign_figure, campaign_title

matplotlib.use("Agg")


def drawn(fig, dpi: float):
    """The figure laid out and drawn at the dpi it is saved with; its renderer."""
    fig.set_dpi(dpi)
    fig.canvas.draw()
    return fig.canvas.get_renderer()


def undrawn_tick_labels(fig) -> set[int]:
    """The tick labels matplotlib keeps for ticks beyond an axis's view limits (it does not draw them)."""
    out = set()
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            lo, hi = sorted(axis.get_view_interval())
            for tick in [*axis.get_major_ticks(), *axis.get_minor_ticks()]:
                if not lo - 1e-9 * (hi - lo) <= tick.get_loc() <= hi + 1e-9 * (hi - lo):
                    out |= {id(tick.label1), id(tick.label2)}
    return out


def texts_outside(fig, renderer) -> list[str]:
    """Every drawn text (titles, labels, tick labels, legends) whose extent leaves the figure."""
    box = fig.bbox
    out = []
    undrawn = undrawn_tick_labels(fig)
    for t in fig.findobj(matplotlib.text.Text):
        if not t.get_visible() or not t.get_text().strip() or id(t) in undrawn:
            continue
        e = t.get_window_extent(renderer)
        if e.x0 < box.x0 - 0.5 or e.y0 < box.y0 - 0.5 or e.x1 > box.x1 + 0.5 or e.y1 > box.y1 + 0.5:
            out.append(t.get_text())
    return out


def suptitle_clear_of_the_axes(fig, renderer) -> bool:
    title = fig._suptitle.get_window_extent(renderer)
    return not any(title.overlaps(ax.get_window_extent(renderer)) for ax in fig.axes)


def labels_collide(labels, renderer) -> bool:
    boxes = [t.get_window_extent(renderer) for t in labels if t.get_visible() and t.get_text()]
    return any(a.overlaps(b) for i, a in enumerate(boxes) for b in boxes[i + 1:])


# ---------------------------------------------------------------- run.png


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("runs")
    with runs_on_a_simulated_clock(servos=True):  # the servos follow the commands on the run's clock
        assert main(["hexapod", "--dry-run", "--cycles", "2", "--freq", "1", "--rate", "50", "--readback", "20",
                     "--quiet", "--allow-fast", "-o", str(out)]) == 0
    (run,) = out.iterdir()
    return run


def test_lateness_is_against_the_awaited_deadline_not_modulo_the_period():
    """At 100 Hz a tick sent 9 ms after its deadline is 9 ms late (modulo 10 ms it read -1 ms); the one
    after it, due 10 ms later, is 1 ms late; a stall that skips ticks shows as the full delay."""
    t = np.array([0.0, 0.019, 0.021, 0.030, 0.0755, 0.080])
    ticks = {"t": t, "stage": np.array(["gait"] * len(t))}
    _, late = lateness_ms(ticks, 100.0)
    np.testing.assert_allclose(late, [0.0, 9.0, 1.0, 0.0, 35.5, 0.0], atol=1e-9)


def test_run_figure_lateness_is_the_schedulers_own_and_the_figure_fits(run_dir, tmp_path):
    run = load_run(run_dir)
    _, late = lateness_ms(run["ticks"], run["meta"]["rate_hz"], gait_duration_s(run["meta"]))
    stats = run["meta"]["ticks"]  # what the scheduler measured while it ran
    assert len(late) == stats["count"] and np.percentile(late, 99) == pytest.approx(stats["lateness_ms_p99"], abs=2e-3)
    fig = run_figure(run_dir)
    renderer = drawn(fig, 110)
    assert texts_outside(fig, renderer) == [] and suptitle_clear_of_the_axes(fig, renderer)
    title = fig._suptitle.get_text().replace("\n", " ")
    assert "hexapod: D = 0.5, phi = 0.3, body rule (phi_0 -0.628 rad), 1 Hz; 2 cycles at 50 Hz" in title
    legends = [t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().get_texts()]
    assert all(t.get_fontsize() >= 7 for ax in fig.axes if ax.get_legend() for t in ax.get_legend().get_texts())
    assert "read back (present.csv)" in legends
    (lateness_line,) = fig.axes[-1].get_lines()
    np.testing.assert_allclose(lateness_line.get_ydata(), late)
    matplotlib.pyplot.close(fig)
    assert main(["plot", str(run_dir), "-o", str(tmp_path / "run.png")]) == 0


def test_run_figure_breaks_its_lines_at_a_readback_gap(run_dir, tmp_path):
    """A readback with nothing from 0 to 1.5 s (every commanded tick read back but those): no line is
    drawn across the gap (it drew a made-up ramp there)."""
    gapped = tmp_path / "gapped"
    gapped.mkdir()
    for name in ("meta.json", "ticks.csv"):
        (gapped / name).write_bytes((run_dir / name).read_bytes())
    joints = json.loads((run_dir / "meta.json").read_text())["joints"]
    with open(run_dir / "ticks.csv", newline="") as f:
        ticks = list(csv.DictReader(f))
    with open(gapped / "present.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t", *joints])
        w.writerows([r["t"], *(r[j] for j in joints)] for r in ticks if not 0.0 < float(r["t"]) < 1.5)
    fig = run_figure(gapped)
    error_axes = fig.axes[len(joints)]
    read_back = [line for ax in fig.axes[:len(joints)] for line in ax.get_lines()
                 if line.get_label() == "read back (present.csv)"]
    for line in [*error_axes.get_lines(), *read_back]:
        x, y = np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)
        drawn_segments = np.isfinite(y[:-1]) & np.isfinite(y[1:])
        spans = (x[:-1] <= 0.0) & (x[1:] >= 1.5)
        assert not (drawn_segments & spans).any(), line.get_label()
    matplotlib.pyplot.close(fig)


# ---------------------------------------------------------------- the analyze figure


def test_analysis_figure_marks_the_analysed_window_and_fits(tmp_path):
    take = parse_take(synthetic_take(name="hexapod", bl_per_cycle=0.3, freq=0.5, gaps=[(5.8, 6.3)]))
    a = analyze(take, freq_hz=0.5, body_length_m=0.25, start_s=1.3, end_s=10.0)
    fig = analysis_figure(a, predicted_bl_per_cycle=0.28, take_path=Path("a rather long take name, session 4.csv"),
                          take_date=take.meta.capture_start)
    renderer = drawn(fig, 110)
    assert texts_outside(fig, renderer) == [] and suptitle_clear_of_the_axes(fig, renderer)
    traj, disp = fig.axes[0], fig.axes[1]
    assert traj.xaxis.get_offset_text().get_text() == "" and traj.yaxis.get_offset_text().get_text() == ""
    assert not labels_collide(traj.get_xticklabels(), renderer)
    assert all(float(x).is_integer() for x in disp.get_xticks())
    legend = [t.get_text() for t in traj.get_legend().get_texts()]
    first, last = np.flatnonzero(a.in_cycles)[[0, -1]]
    assert f"first analysed frame, {a.time[first]:.2f} s" in legend and f"last analysed frame, {a.time[last]:.2f} s" \
        in legend and "outside the analysed cycles" in legend
    assert a.time[first] == pytest.approx(1.3, abs=1 / 120)
    matplotlib.pyplot.close(fig)


# ---------------------------------------------------------------- fig6


@pytest.fixture(scope="module")
def campaign_report(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("fig6")
    plan = write_plan(tmp, "robot: hexapod\ndefaults: {freq: 2, cycles: 2, rate: 50, trials: 1, D: 0.5}\n"
                           "gaits:\n  - {phi: 0.3, body: none}\n  - {phi: 0.7, body: none}\n"
                           "  - {phi: 0.45, phase_offset: -0.75pi}\n")
    folder = tmp / "sweep"
    with runs_on_a_simulated_clock(servos=True):  # takes match trials by t0_utc, which moves with it
        assert run_campaign(plan, folder) == 0
    takes = tmp / "takes"
    takes.mkdir()
    for r in read_index(folder):
        (takes / f"t{r['trial']}.csv").write_bytes(take_for(folder, r))
    return analyze_campaign(folder, takes, tmp / "out", AnalysisOptions())


def test_fig6_model_meets_every_measured_gait_and_says_what_it_shows(campaign_report):
    report = campaign_report
    gaits = [r for r in report.rows if r["kind"] == "gait"]
    robot = load_robot("hexapod")
    fig = campaign_figure(gaits, report.curves, title=campaign_title("hexapod", "sweep", gaits))
    renderer = drawn(fig, 120)
    assert texts_outside(fig, renderer) == []
    (ax,) = fig.axes
    points = {(round(float(x), 6), round(float(y), 6)) for line in ax.get_lines() if line.get_marker() == "D"
              for x, y in zip(line.get_xdata(), line.get_ydata())}
    for g in gaits:  # the explicit phi_0 gait too: the model's value at each measured gait, drawn
        body = g["body"] or None
        p = predict(robot, 0.5, g["phi"], body=body, phase_offset=None if body else g["phase_offset"])
        assert (round(g["phi"], 6), round(p.bl_per_cycle, 6)) in points
    ((phis, bl),) = report.curves.values()  # straight back: a dense curve, through the model's points
    assert np.max(np.diff(phis)) <= 0.025 + 1e-9 and phis[0] <= 0.025 and phis[-1] >= 0.975
    for g in (g for g in gaits if g["body"] == "none"):
        assert bl[np.isclose(phis, g["phi"])][0] == pytest.approx(predict(robot, 0.5, g["phi"], body="none").bl_per_cycle)
    legend = [t.get_text() for t in fig.legends[0].get_texts()]
    assert "measured, straight back: mean ± SD over cycles" in legend and "model at each measured gait" in legend
    assert "measured, phi_0 given: mean ± SD over cycles" in legend
    assert ax.get_title() == "hexapod, sweep: D = 0.5, 2 Hz, n = 1 trial(s) x 2 cycle(s) per gait"
    matplotlib.pyplot.close(fig)
    assert report.figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_report_md_keeps_one_precision_and_says_what_stability_0_means(campaign_report):
    text = campaign_report.markdown.read_text()
    assert "0 % means it is never inside, or that at some instant all legs of one side" in text
    for g in (r for r in campaign_report.rows if r["kind"] == "gait"):
        line = next(x for x in text.splitlines() if x.startswith(f"| {g['gait']} |"))
        cells = [c.strip() for c in line.strip("|").split("|")]
        assert cells[4] == f"{g['predicted_bl']:.3f}" and cells[5] == f"{100 * g['predicted_stability']:.0f} %"
        assert cells[3].startswith(f"{g['bl_mean']:.3f}")
