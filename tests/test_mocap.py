"""Live motion capture: the NatNet reader against packets built here from the packet
description, the virtual Motive against an independent client (the `natnet` package, which
parses packets itself), and dry runs with --mocap virtual end to end (real processes) through
`analyze RUN_DIR` (in this process)."""

from __future__ import annotations

import io
import json
import struct
import subprocess
import sys
import threading
import time

import pytest
from quick_robot import quick_robot
from rich.console import Console

from gaitrun.robots import load_robot
from gaitrun.runner.display import RunDisplay
from gaitrun.runner.mocap_recorder import MOCAP_HEADER, MocapRecorder
from gaitrun.runner.runlog import CsvStream, RunLog
from gaitrun.tracking import natnet
from gaitrun.tracking.mocap_run import StreamedAnalysis
from gaitrun.tracking.natnet_client import NatNetClient
from gaitrun.tracking.virtual_motive import Options, VirtualMotive, Walk

POS, QUAT = (0.1, 0.05, -0.2), (0.0, 0.38268343, 0.0, 0.92387953)
HEXAPOD = quick_robot("hexapod")  # its file with 0.3 s ramp minimums: the runs' recordings, seconds sooner


def _message(message_id: int, payload: bytes) -> bytes:
    return struct.pack("<HH", message_id, len(payload)) + payload


def _frame_41(number: int, timestamp: float, valid: bool) -> bytes:
    """NatNet 4.1: every section's count is followed by its size; sections others than rigid
    bodies carry data here so the reader must skip them by size."""
    def sized(count: int, body: bytes) -> bytes:
        return struct.pack("<ii", count, len(body)) + body
    markerset = b"hexapod\0" + struct.pack("<i3f", 1, 1.0, 2.0, 3.0)
    rb = struct.pack("<i3f4ffh", 7, *POS, *QUAT, 0.0012, 1 if valid else 0)
    other = struct.pack("<i3f4ffh", 3, 9.0, 9.0, 9.0, 0, 0, 0, 1, 0.0, 1)
    skeleton = struct.pack("<ii", 1, 1) + other
    labeled = struct.pack("<i3ffhf", 65537, 1.0, 2.0, 3.0, 0.014, 0, 0.0001)
    plate = struct.pack("<iii3f", 1, 1, 3, 1.0, 2.0, 3.0)
    suffix = struct.pack("<IId3QIIh", 0, 0, timestamp, 11, 22, 33, 4, 5, 0)
    return (struct.pack("<i", number) + sized(1, markerset) + sized(1, struct.pack("<3f", 4.0, 5.0, 6.0))
            + sized(2, other + rb) + sized(1, skeleton) + sized(1, b"\x00" * 20) + sized(1, labeled)
            + sized(1, plate) + sized(0, b"") + suffix)


def _frame_30(number: int, timestamp: float) -> bytes:
    """NatNet 3.0: no sizes, no assets; every section is walked."""
    rb = struct.pack("<i3f4ffh", 7, *POS, *QUAT, 0.0012, 1)
    return (struct.pack("<i", number) + struct.pack("<i", 1) + b"all\0" + struct.pack("<i3f", 1, 1.0, 2.0, 3.0)
            + struct.pack("<i3f", 1, 4.0, 5.0, 6.0) + struct.pack("<i", 1) + rb
            + struct.pack("<iii", 1, 2, 1) + struct.pack("<i3f4ffh", 9, 0, 0, 0, 0, 0, 0, 1, 0.0, 1)
            + struct.pack("<i", 1) + struct.pack("<i3ffhf", 1, 1.0, 2.0, 3.0, 0.01, 0, 0.0)
            + struct.pack("<iiii2f", 1, 4, 1, 2, 0.5, 0.5) + struct.pack("<i", 0)
            + struct.pack("<IId3Qh", 0, 0, timestamp, 1, 2, 3, 0))


@pytest.mark.parametrize("version, build", [((4, 1), lambda: _frame_41(42, 12.5, True)),
                                            ((3, 0), lambda: _frame_30(42, 12.5))])
def test_frame_reader_finds_the_rigid_body_and_timestamp_behind_every_section(version, build):
    message_id, payload = natnet.split_message(_message(7, build()))
    frame = natnet.parse_frame(payload, version)
    assert message_id == natnet.NAT_FRAMEOFDATA and frame.number == 42 and frame.timestamp == 12.5
    body = frame.rigid_body(7)
    assert body.position == pytest.approx(POS) and body.rotation == pytest.approx(QUAT)
    assert body.tracking_valid and body.marker_error == pytest.approx(0.0012)


def test_frame_reader_reads_the_tracking_valid_bit_and_refuses_a_cut_packet():
    assert not natnet.parse_frame(_frame_41(1, 0.0, False), (4, 1)).rigid_body(7).tracking_valid
    with pytest.raises(natnet.NatNetError, match="cut short"):
        natnet.parse_frame(_frame_41(1, 0.0, True)[:-20], (4, 1))


def test_model_definitions_name_the_rigid_bodies_in_41_and_30():
    rb41 = b"hexapod\0" + struct.pack("<ii3fi", 5, -1, 0, 0, 0, 1) + struct.pack("<3fi", 0, 0, 0, 0) + b"m1\0"
    ms = b"all\0" + struct.pack("<i", 1) + b"m1\0"
    p41 = struct.pack("<i", 2) + struct.pack("<ii", 0, len(ms)) + ms + struct.pack("<ii", 1, len(rb41)) + rb41
    assert natnet.parse_model_definitions(p41, (4, 1)) == {"hexapod": 5}
    rb30 = b"hexapod\0" + struct.pack("<ii3fi", 5, -1, 0, 0, 0, 1) + struct.pack("<3fi", 0, 0, 0, 0)
    p30 = struct.pack("<i", 2) + struct.pack("<i", 0) + ms + struct.pack("<i", 1) + rb30
    assert natnet.parse_model_definitions(p30, (3, 0)) == {"hexapod": 5}


def test_an_old_natnet_stream_is_refused_with_what_to_do():
    with pytest.raises(natnet.NatNetError, match="NatNet 3.0 to 4.1"):
        natnet.check_version((2, 10, 0, 0))


def test_virtual_motive_speaks_natnet_to_an_independent_client():
    """The `natnet` package parses the server's info, model definitions and frames itself."""
    from natnet import NatNetClient as Independent

    got, descs, enough = [], [], threading.Event()

    def on_frame(f):
        got.append(f)
        if len(got) >= 30:
            enough.set()

    with VirtualMotive("hexapod", Walk(0.1, 0.0, 0.0, 1.0), Options(rate_hz=240.0)) as vm:
        vm.walk_between(vm.clock(), None)
        client = Independent(server_ip_address="127.0.0.1", local_ip_address="127.0.0.1", command_port=vm.port,
                             use_multicast=False)
        client.on_data_frame_received_event.handlers.append(on_frame)
        described = threading.Event()
        client.on_data_description_received_event.handlers.append(lambda d: (descs.append(d), described.set()))
        client.connect()
        client.request_modeldef()
        client.run_async()
        assert enough.wait(10.0) and described.wait(10.0)  # frames and the model definition both came
        version = str(client.server_info.nat_net_protocol_version)
        client.shutdown()
        expected = {f.prefix.frame_number: vm.pose(vm._t_start + f.suffix.timestamp) for f in got[5:30]}
    assert version == "4.1.0.0"
    assert descs and descs[0].rigid_bodies[0].name == "hexapod" and descs[0].rigid_bodies[0].id_num == 1
    for f in got[5:30]:
        rb = f.rigid_bodies[0]
        assert rb.id_num == 1 and rb.tracking_valid
        position, quat = expected[f.prefix.frame_number]  # the pose at the frame's own timestamp
        assert rb.pos == pytest.approx(position, abs=1e-6) and rb.rot == pytest.approx(quat, abs=1e-6)
    numbers = [f.prefix.frame_number for f in got]
    assert numbers == sorted(numbers)


def test_the_project_client_gets_the_rigid_body_id_and_stamped_frames():
    with VirtualMotive("quadruped", Walk(0.1, 0.0, 0.0, 1.0), rigid_body_id=4) as vm:
        client = NatNetClient("127.0.0.1", vm.port)
        assert client.connect().natnet_version == (4, 1, 0, 0)
        assert client.rigid_bodies() == {"quadruped": 4}
        frames, enough = [], threading.Event()
        client.listen(lambda arrival, f: (frames.append((arrival, f)), len(frames) >= 10 and enough.set()))
        assert enough.wait(10.0)
        client.close()
    arrivals = [a for a, _ in frames]
    assert arrivals == sorted(arrivals) and all(f.rigid_body(4) is not None for _, f in frames)


def _gaitrun(args: list[str], cwd) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "gaitrun", *args], capture_output=True, text=True, cwd=cwd,
                          stdin=subprocess.DEVNULL, timeout=180)


def _analysed(args: list[str], capsys) -> str:
    """An analysis command's stdout, run in this process (the recording runs are the processes
    under test; their analysis reads only their files)."""
    from gaitrun.cli import main

    capsys.readouterr()
    code = main(args)
    said = capsys.readouterr()
    assert code == 0, said.out + said.err
    return said.out


def _one_run(tmp_path) -> tuple:
    (run,) = [p for p in (tmp_path / "runs").iterdir()]
    return run, json.loads((run / "meta.json").read_text())


def test_dry_run_with_virtual_mocap_analyses_to_the_predicted_bl_per_cycle(tmp_path, capsys):
    from gaitrun.gaits.mechanics.predict import predict

    proc = _gaitrun([HEXAPOD, "--D", "0.5", "--phi", "0.3", "--dry-run", "--mocap", "virtual", "--cycles", "2",
                     "--rate", "50", "--noise", "0.2", "-o", str(tmp_path / "runs"), "--json"], tmp_path)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    reported = json.loads(proc.stdout.splitlines()[-1])["mocap"]  # the run's own final report
    run, meta = _one_run(tmp_path)
    m = meta["mocap"]
    assert m["connected"] and m["rigid_body"] == "hexapod" and m["frames"] > 100 and m["gaps"] == 0
    assert isinstance(m["clock_offset_s"], float) and (run / "mocap.csv").is_file()
    out = json.loads(_analysed(["analyze", HEXAPOD, str(run), "--json"], capsys))
    p = predict(load_robot("hexapod"), 0.5, 0.3, phase_offset=meta["gait"]["phase_offset"])
    assert len(out["cycles"]) == 2
    assert out["bl_per_cycle"]["mean"] == pytest.approx(p.bl_per_cycle, rel=0.01)
    assert reported["bl_per_cycle"] == out["bl_per_cycle"] and reported["cycles"] == 2  # the same numbers


def test_the_stream_stopping_mid_run_is_a_note_and_the_run_completes(tmp_path):
    proc = _gaitrun([quick_robot("quadruped"), "--dry-run", "--mocap", "virtual", "--mocap-stop-after", "200", "--cycles", "2",
                     "--rate", "50", "-o", str(tmp_path / "runs"), "--json"], tmp_path)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    run, meta = _one_run(tmp_path)
    assert meta["stop_reason"] == "completed"
    assert meta["mocap"]["frames"] <= 200
    assert any("stream stopped" in n for n in meta["mocap"]["notes"]), meta["mocap"]
    events = [json.loads(line) for line in (run / "events.jsonl").read_text().splitlines()]
    assert any(e["kind"] == "mocap_note" and "stream stopped" in e["message"] for e in events)
    gait = [line.split(",") for line in (run / "ticks.csv").read_text().splitlines() if ",gait," in line]
    assert float(gait[-1][0]) >= 2 / meta["gait"]["freq_hz"] - 2 / 50  # the gait streamed to its end


def test_no_natnet_server_stops_the_run_before_torque_on(tmp_path):
    proc = _gaitrun(["quadruped", "--dry-run", "--mocap", "127.0.0.1:9", "--cycles", "1", "--rate", "50",
                     "-o", str(tmp_path / "runs")], tmp_path)
    out = proc.stdout + proc.stderr
    assert proc.returncode != 0 and "Traceback" not in out and "NatNet server" in out, out
    run, _ = _one_run(tmp_path)
    kinds = [json.loads(line)["kind"] for line in (run / "events.jsonl").read_text().splitlines()]
    assert "torque_on_requested" not in kinds and "torque_off" in kinds


def _fed_recorder(tmp_path, walk: Walk, cycles: int):
    """A recorder analysing live, fed frames by hand (no socket): (recorder, feed(until_s), display)."""
    robot = load_robot("hexapod")
    now = [0.0]
    rec = MocapRecorder("127.0.0.1", 0, "hexapod", lambda: now[0], analysis=StreamedAnalysis.of(robot, walk.freq_hz,
                                                                                                   cycles))
    rec.rigid_body_id, rec._csv = 1, CsvStream(tmp_path / "mocap.csv", MOCAP_HEADER)
    display = RunDisplay(Console(file=io.StringIO(), width=80), cycles, enabled=True, clock=lambda: now[0])
    display.motion = rec
    poses = VirtualMotive("hexapod", walk, forward=robot.tracking.forward_axis, up=robot.tracking.up_axis)
    poses.sock.close()  # only its poses: the walk starts at t = 0
    poses.walk_between(0.0, None)
    rec.set_t0(0.0, cycles / walk.freq_hz)
    fed = [-60]  # frame n at t = n / 120 s: half a second before the gait

    def feed(until_s: float) -> None:
        while fed[0] / 120 <= until_s + 1e-9:
            t = fed[0] / 120
            position, quat = poses.pose(t)
            now[0] = t
            rec._on_frame(t, natnet.Frame(fed[0] + 60, t + 3.0, (natnet.RigidBodyPose(
                1, tuple(position), tuple(quat), 0.0, True),), 0))
            fed[0] += 1
    return rec, feed, display


def test_the_live_display_shows_the_bl_per_cycle_of_the_cycles_completed(tmp_path):
    """0.05 m per cycle is 0.2 BL of the hexapod's 0.25 m: the display's mocap line says so once the
    frames' clock has passed a cycle's end, from what the listener computed."""
    rec, feed, display = _fed_recorder(tmp_path, Walk(0.05, 0.0, 0.0, 0.5), cycles=3)
    feed(1.9)
    line = display.render().plain.splitlines()[2]
    assert line.startswith("mocap") and "no whole cycle yet" in line and "travelled 0.047 m (0.19 BL)" in line
    feed(4.0)  # two cycles of 2 s ended
    assert rec.live.cycles == 2 and rec.live.bl_per_cycle == pytest.approx(0.2, abs=1e-5)
    line = display.render().plain.splitlines()[2]
    assert "travelled 0.100 m (0.40 BL)  0.2000 BL/cycle over 2 cycles" in line, line
    assert display.motion_latency_s and display.motion_latency_s[-1] == 0.0  # shown at the frame's arrival
    feed(7.0)  # past the run's 3 cycles: the analysis stops at them
    assert rec.live.cycles == 3


def test_the_measured_clock_offset_carries_motive_being_5_s_off(tmp_path):
    """The run's t = NatNet's timestamp + clock_offset_s: with Motive's clock 5 s ahead (and frames
    stamped from the server's start) the offset measured is the server's start - t0 - 5 s."""
    with VirtualMotive("hexapod", Walk(0.05, 0.0, 0.0, 0.5), Options(rate_hz=240.0, clock_offset_s=5.0)) as vm:
        log = RunLog(tmp_path, "hexapod", {})
        rec = MocapRecorder("127.0.0.1", vm.port, "hexapod", time.monotonic)
        enough, on_frame = threading.Event(), rec._on_frame
        rec._on_frame = lambda arrival, f: (on_frame(arrival, f), rec.seen.rows >= 60 and enough.set())
        rec.start(log)
        t0 = time.monotonic()
        rec.set_t0(t0, 1.0)
        assert enough.wait(10.0)
        meta, _ = rec.close()
        log.close("completed")
    assert meta["clock_offset_s"] == pytest.approx(vm._t_start - t0 - 5.0, abs=0.1)


def test_faults_of_the_stream_leave_the_gait_alone_and_the_notes_say_what_happened(tmp_path, capsys):
    """Frames out of order (every 50th), the rigid body untracked for 0.5 s in the second cycle, and
    Motive's clock 5 s off: the run completes (exit 0, every gait tick streamed), the notes count the
    reordered frames and give the untracked interval, its cycle is left out, the other one is the model's."""
    from gaitrun.gaits.mechanics.predict import predict

    proc = _gaitrun(["hexapod", "--D", "0.5", "--phi", "0.3", "--dry-run", "--mocap", "virtual", "--cycles", "2",
                     "--rate", "50", "--mocap-swap-every", "50", "--mocap-untracked-at", "300", "--clock-offset", "5",
                     "-o", str(tmp_path / "runs"), "--json"], tmp_path)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    run, meta = _one_run(tmp_path)
    m = meta["mocap"]
    # a loaded machine skips some ticks on its own (10 % seen beside two busy loops); a stream that
    # held the runner up would skip most of them
    assert meta["stop_reason"] == "completed" and meta["ticks"]["skipped_fraction"] < 0.25
    gait = [line.split(",") for line in (run / "ticks.csv").read_text().splitlines() if ",gait," in line]
    assert float(gait[-1][0]) >= 2 / meta["gait"]["freq_hz"] - 2 / 50  # the gait streamed to its end
    # a late frame is reordered, not lost (but the run's end can fall between a pair: the last one never comes)
    assert m["out_of_order"] >= 5 and m["frames_missing"] <= 1
    assert any("out of order" in n and "frame order" in n for n in m["notes"])
    ((start, end, frames),) = m["untracked_spans"]  # frames 300..359 of the walk at 120 Hz, on NatNet's clock
    assert frames == 60 and start == pytest.approx(2.5, abs=0.02) and end - start == pytest.approx(0.5, abs=1 / 120 + 1e-3)  # one frame lost (frames_missing) may hide its end
    assert any("untracked in 60 frame(s): t = 2.5" in n for n in m["notes"]), m["notes"]
    out = json.loads(_analysed(["analyze", "hexapod", str(run), "--json"], capsys))
    assert [c["index"] for c in out["cycles"]] == [0]  # the cycle the gap touches is left out of BL
    assert any("dropped 1 of 2 cycles" in n for n in out["notes"])
    p = predict(load_robot("hexapod"), 0.5, 0.3, phase_offset=meta["gait"]["phase_offset"])
    assert out["cycles"][0]["bl"] == pytest.approx(p.bl_per_cycle, rel=0.01)


def _take_of(run, name: str, scale: float = 1.0) -> bytes:
    """A Motive export of the run's own frames (positions times ``scale``), as a lab's take would be."""
    import numpy as np

    from gaitrun.tracking.motive_writer import AssetColumns, format_take

    rows = np.loadtxt(run / "mocap.csv", delimiter=",", skiprows=1, ndmin=2)
    rows = rows[np.argsort(rows[:, 2])]
    body = AssetColumns("Rigid Body", "hexapod", position=rows[:, 3:6] * scale, rotation=rows[:, 6:10])
    return format_take(np.arange(len(rows)), 120.0, [body], take_name=name)


@pytest.mark.long
def test_a_campaign_with_mocap_virtual_analyses_streamed_motion_on_the_model_curve_and_cross_checks_takes(tmp_path,
                                                                                                         capsys):
    """`mocap: virtual` in a campaign file: every trial records its stream, `campaign analyze` needs no
    takes and puts each gait within 1 % of predict (Fig. 6's points on the model's curve). Given takes as
    well, the streamed value stays the trial's and the take is compared: the same motion agrees, one
    10 % too far is flagged."""
    plan = tmp_path / "c.yaml"
    plan.write_text(f"robot: {HEXAPOD}\nmocap: virtual\ndefaults: {{cycles: 2, rate: 50, trials: 1, D: 0.5}}\n"
                    "gaits:\n  - {phi: 0.3}\n  - {phi: 0.7}\n")
    folder = tmp_path / "camp"
    proc = _gaitrun(["campaign", "run", str(plan), "--dry-run", "--yes", "--quiet", "-o", str(folder)], tmp_path)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert proc.stdout.count("BL/cycle over 2 cycles") == 2  # each trial's streamed BL/cycle, said after it
    rows = json.loads(_analysed(["campaign", "analyze", str(folder), "--json"], capsys))["rows"]
    gaits = [r for r in rows if r["kind"] == "gait"]
    assert len(gaits) == 2 and all(r["n_cycles"] == 2 for r in gaits)
    for r in gaits:
        assert r["bl_mean"] == pytest.approx(r["predicted_bl"], rel=0.01), r
    assert all(r["matched_by"] == "streamed (mocap.csv)" for r in rows if r["kind"] == "trial")
    assert (folder / "analysis" / "fig6.png").is_file()

    index = (folder / "campaign.csv").read_text().splitlines()
    runs = {int(line.split(",")[0]): folder / line.split(",")[11] for line in index[1:]}
    takes = tmp_path / "takes"
    takes.mkdir()
    (takes / "Take 001.csv").write_bytes(_take_of(runs[1], "Take 001"))
    (takes / "Take 002.csv").write_bytes(_take_of(runs[2], "Take 002", scale=1.1))
    head = index[0].split(",")
    named = [index[0]]
    for line in index[1:]:
        cells = line.split(",")
        cells[head.index("take")] = f"Take 00{cells[0]}"
        named.append(",".join(cells))
    (folder / "campaign.csv").write_text("\n".join(named) + "\n")
    report = json.loads(_analysed(["campaign", "analyze", str(folder), "--takes", str(takes), "--json"], capsys))
    trials = {r["trial"]: r for r in report["rows"] if r["kind"] == "trial"}
    assert "cross-check: take Take 001.csv" in trials[1]["notes"] and "they agree" in trials[1]["notes"]
    assert "warning: cross-check: take Take 002.csv" in trials[2]["notes"] and "disagree" in trials[2]["notes"]
    assert trials[2]["bl_mean"] == pytest.approx(trials[2]["predicted_bl"], rel=0.01)  # the streamed value
    assert any("cross-check of 2 trials" in line and "1 agree" in line and "trial 2 disagree" in line
               for line in report["lines"])


@pytest.mark.parametrize("order, span", [
    # frames 0..9 at 120 Hz, 3..6 untracked; one pair arrives swapped
    ([0, 1, 2, 3, 4, 5, 7, 6, 8, 9], (3, 7, 4)),  # the last untracked frame after the first tracked one
    ([0, 1, 2, 4, 3, 5, 6, 7, 8, 9], (3, 7, 4)),  # the first untracked frame after the second
    ([0, 1, 3, 2, 4, 5, 6, 7, 8, 9], (3, 7, 4)),  # a tracked frame late into the untracked run
    ([0, 1, 2, 3, 4, 5, 6, 7, 8, 9], (3, 7, 4)),  # in order
])
def test_an_untracked_run_is_one_span_whatever_order_its_frames_arrive_in(order, span):
    """A frame out of order belongs to the run of frames it was captured in: the span runs from the
    first untracked frame's timestamp to the first tracked one after it, with every untracked frame."""
    from gaitrun.runner.mocap_recorder import MocapRecorder

    recorder = MocapRecorder("127.0.0.1", 1510, "hexapod", lambda: 0.0)
    for n in order:
        recorder._note_tracking(n / 120, not 3 <= n <= 6)
    a, b, frames = span
    assert recorder.untracked_spans == [(a / 120, b / 120, frames)]
