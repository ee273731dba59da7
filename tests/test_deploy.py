"""aac_jax.deploy: the frame conversion against the env's own observation, and the bridge and
the loopback vehicle talking real MAVLink 2 over UDP on 127.0.0.1, each in its own process.

One vehicle process serves the module's flights in turn (it is left landed and disarmed after
each); the tests' own ground station (pymavlink in this process) plays a second, hostile or
slow, peer.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import threading
import time

import jax
import jax.numpy as jnp
import numpy as np
import pytest

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

from aac_jax import envs  # noqa: E402
from aac_jax.advising import adviser as adviser_lib  # noqa: E402
from aac_jax.cli import subprocess_argv  # noqa: E402
from aac_jax.deploy import frames, link  # noqa: E402
from aac_jax.deploy import policy as policy_lib

mavlink = mavutil.mavlink
KEY = bytes(range(32))
ADVISER = (1.3, 0.1, 0.1, 0.1)


# ---- frames -------------------------------------------------------------------------------------
def _random_physics(env, key):
    k_q, k_v, k_w, k_p, k_f = jax.random.split(key, 5)
    quat = jax.random.normal(k_q, (4,))
    quat = quat / jnp.linalg.norm(quat)
    phys = env.physics_at_rest()
    data = phys.data.replace(
        qpos=jnp.concatenate([jax.random.normal(k_p, (3,)), quat]),
        qvel=jnp.concatenate([jax.random.normal(k_v, (3,)), jax.random.normal(k_w, (3,))]),
    )
    return phys.replace(data=data, specific_force=jax.random.normal(k_f, (3,)) * 5)


@pytest.mark.parametrize("variant", ["paper", "px4_1400g"])
def test_observation_from_px4_telemetry_equals_the_envs_observation(variant):
    env = envs.make("quadcopter", variant=variant)
    for i in range(20):
        phys = _random_physics(env, jax.random.PRNGKey(i))
        expected_obs, expected_goal = env._observe(phys)
        telemetry = frames.telemetry_from_sim(phys.data.qpos, phys.data.qvel, phys.specific_force)
        obs, achieved = frames.observation_from_telemetry(telemetry, env.constants.true_accelerometer)
        np.testing.assert_allclose(obs, np.asarray(expected_obs), atol=2e-5)
        np.testing.assert_allclose(achieved, np.asarray(expected_goal), atol=1e-6)


def test_frame_round_trips():
    rng = np.random.default_rng(0)
    for _ in range(100):
        v = rng.normal(size=3)
        np.testing.assert_allclose(frames.sim_to_ned(frames.ned_to_sim(v)), v)
        roll, pitch, yaw = rng.uniform(-1.4, 1.4), rng.uniform(-1.4, 1.4), rng.uniform(-3.1, 3.1)
        q = frames.quaternion_from_euler(roll, pitch, yaw)
        assert abs(np.linalg.norm(q) - 1) < 1e-12
        np.testing.assert_allclose(
            frames.rotation_from_quaternion(q), frames.rotation_from_euler(roll, pitch, yaw), atol=1e-12
        )
        np.testing.assert_allclose(
            frames.euler_from_rotation(frames.rotation_from_euler(roll, pitch, yaw)), (roll, pitch, yaw), atol=1e-9
        )
        np.testing.assert_allclose(
            frames.euler_sim_to_ned(*frames.euler_ned_to_sim(roll, pitch, yaw)), (roll, pitch, yaw)
        )
        r_ned = frames.rotation_from_euler(roll, pitch, yaw)
        r_sim = frames.rotation_from_euler(*frames.euler_ned_to_sim(roll, pitch, yaw))
        np.testing.assert_allclose(r_sim, np.diag(frames.FLIP) @ r_ned @ np.diag(frames.FLIP), atol=1e-12)


def test_known_attitudes():
    deg = np.pi / 180
    # nose up 30 deg in PX4's convention: the nose points up in the z-up sim world
    nose = frames.rotation_from_euler(*frames.euler_ned_to_sim(0.0, 30 * deg, 0.0)) @ [1, 0, 0]
    np.testing.assert_allclose(nose, [np.cos(30 * deg), 0, 0.5], atol=1e-12)
    # heading east (yaw 90 deg NED): the nose points east, which is -y in the sim's x-north y-west world
    nose = frames.rotation_from_euler(*frames.euler_ned_to_sim(0.0, 0.0, 90 * deg)) @ [1, 0, 0]
    np.testing.assert_allclose(nose, [0, -1, 0], atol=1e-12)
    # right wing down 20 deg (roll > 0 in FRD): the sim body's left (+y) axis rises
    left = frames.rotation_from_euler(*frames.euler_ned_to_sim(20 * deg, 0.0, 0.0)) @ [0, 1, 0]
    np.testing.assert_allclose(left, [0, np.cos(20 * deg), np.sin(20 * deg)], atol=1e-12)
    # at rest, level: PX4's accelerometer reads -g on FRD z; as the true specific force in FLU it is +g
    level = frames.Telemetry(
        np.zeros(3), np.array([1.0, 2.0, -0.5]), np.zeros(3), np.zeros(3), np.array([0.0, 0.0, -9.8])
    )
    obs, achieved = frames.observation_from_telemetry(level, true_accelerometer=True)
    np.testing.assert_allclose(obs[3:6], [0, 0, 9.8], atol=1e-6)
    np.testing.assert_allclose(achieved, [1.0, -2.0, 0.5])  # north 1, east 2 (= -y), climbing 0.5
    obs, _ = frames.observation_from_telemetry(level, true_accelerometer=False)
    np.testing.assert_allclose(obs[3:6], [0, 0, -9.8], atol=1e-6)  # rlschool's gravity-only reading


def test_attitude_target_round_trip_and_thrust_mapping():
    env = envs.make("quadcopter")
    setpoint = policy_lib.setpoint_of_action([0.5, 1.0, -0.5, 0.25], env.config)
    assert setpoint == pytest.approx((1.0, 0.2, -0.1, 0.05))
    target = policy_lib.attitude_target(setpoint, body_vz=0.4, env=env)
    roll, pitch, yaw = frames.euler_ned_to_sim(*frames.euler_from_rotation(frames.rotation_from_quaternion(target.q)))
    assert (pitch, roll, yaw) == pytest.approx((0.2, -0.1, 0.05), abs=1e-9)
    # the vehicle's collective thrust * V_max equals the sim's vz law 3 (1.0 - 0.4) + 5 V
    assert target.thrust * env.config.voltage_limits[1] == pytest.approx(3.0 * 0.6 + 5.0)
    assert policy_lib.hold_target(env).thrust * 15.0 == pytest.approx(5.0)


def test_mode_packing_and_bad_keys(tmp_path):
    assert link.pack_custom_mode(link.MAIN_OFFBOARD) == 6 << 16
    assert link.unpack_custom_mode(link.pack_custom_mode(link.MAIN_AUTO, link.SUB_AUTO_LAND)) == (4, 6)
    (tmp_path / "hex").write_text(KEY.hex() + "\n")
    (tmp_path / "raw").write_bytes(KEY)
    (tmp_path / "short").write_bytes(b"abc")
    assert link.read_signing_key(str(tmp_path / "hex")) == KEY == link.read_signing_key(str(tmp_path / "raw"))
    with pytest.raises(ValueError, match="32 raw bytes or 64 hex"):
        link.read_signing_key(str(tmp_path / "short"))
    with pytest.raises(ValueError, match="cannot read"):
        link.read_signing_key(str(tmp_path / "missing"))


# ---- processes -------------------------------------------------------------------------------------
QUAD_TRAIN = ["train", "--env", "quadcopter", "--her", "future", "--train-adviser", "1.3,0.01,0.01",
              "--total-steps", "3000", "--eval-interval", "1500", "--eval-horizon", "50", "--steady-state-window",
              "10", "--learning-starts", "500", "--buffer-size", "5000", "--hidden-sizes", "32,32",
              "--env-set", "max_steps=200", "--no-progress"]  # fmt: skip


@pytest.fixture(scope="module")
def quad_run(across_passes, cli):
    """A quadcopter policy trained briefly by the CLI (its flying is poor; the plumbing is what is
    tested), once per source tree: the realtime pass reuses the first pass's (tests copy nothing
    into it; flights write under --out or their own tmp folders)."""

    def make(folder):
        proc = cli(*QUAD_TRAIN, "--out", str(folder / "quad"))
        assert proc.returncode == 0, proc.stderr[-2000:]

    return str(across_passes("quad-run", QUAD_TRAIN, make) / "quad")


class Vehicle:
    def __init__(self, tmp, port):
        self.port, self.log = port, tmp / "vehicle.jsonl"
        (tmp / "key").write_bytes(KEY)
        self.key_file = str(tmp / "key")
        self.proc = subprocess.Popen(
            subprocess_argv(
                "sim-vehicle",
                "--listen",
                f"udpout:127.0.0.1:{port}",
                "--signing-key",
                self.key_file,
                "--land-speed",
                "2.0",
                "--log",
                str(self.log),
            ),
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        deadline = time.time() + 60
        while not self.events("start"):
            assert self.proc.poll() is None, self.proc.stderr.read()[-2000:]
            assert time.time() < deadline, "the vehicle did not start"
            time.sleep(0.2)
        self.local_port = self.events("start")[0]["local_port"]

    def events(self, kind=None):
        if not self.log.exists():
            return []
        lines = [json.loads(x) for x in self.log.read_text().splitlines() if x.strip()]
        return [e for e in lines if kind is None or e["event"] == kind]

    def stop(self):
        self.proc.send_signal(signal.SIGTERM)
        out, err = self.proc.communicate(timeout=30)
        assert self.proc.returncode == 0, err[-2000:]
        return json.loads(out.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def realtime_load():
    """With AAC_JAX_TEST_LOAD=1, every core is kept busy (tests/helpers.cpu_load) while this
    module's flights run: the realtime pass under load (docs/tutorials/mavlink.md)."""
    import contextlib

    from helpers import cpu_load

    with cpu_load() if os.environ.get("AAC_JAX_TEST_LOAD") == "1" else contextlib.nullcontext() as pids:
        yield pids


@pytest.fixture(scope="module")
def vehicle(tmp_path_factory, realtime_load):
    v = Vehicle(tmp_path_factory.mktemp("vehicle"), link.free_port())
    yield v
    if v.proc.poll() is None:
        v.proc.kill()
        v.proc.wait()


def _bridge(vehicle, out, *args):
    return subprocess.Popen(
        subprocess_argv(
            "fly",
            "--connect",
            f"udpin:127.0.0.1:{vehicle.port}",
            "--signing-key",
            vehicle.key_file,
            "--out",
            str(out),
            *args,
        ),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _wait_for(proc, marker, timeout):
    """Read the bridge's stderr until ``marker``; returns the lines read."""
    lines, deadline = [], time.time() + timeout
    while time.time() < deadline:
        line = proc.stderr.readline()
        if not line:
            break
        lines.append(line)
        if marker in line:
            return lines
    pytest.fail(f"{marker!r} not seen in {timeout} s: {''.join(lines)[-2000:]}")


class GroundStation:
    """This test process on the bridge's port: listens to the vehicle, sends what a test needs."""

    def __init__(self, port, key=None):
        self.conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=200, source_component=1)
        if key is not None:
            self.conn.setup_signing(key, sign_outgoing=True, allow_unsigned_callback=lambda *_: False)
        self.heartbeats = []

    def collect(self, seconds, kinds=None):
        messages, deadline = [], time.time() + seconds
        while time.time() < deadline:
            msg = self.conn.recv_match(blocking=True, timeout=0.05)
            if msg is None or msg.get_type() == "BAD_DATA":
                continue
            if msg.get_type() == "HEARTBEAT":
                self.heartbeats.append(msg)
            if kinds is None or msg.get_type() in kinds:
                messages.append(msg)
        return messages

    def mode(self):
        beat = self.heartbeats[-1]
        return link.unpack_custom_mode(beat.custom_mode), bool(beat.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)

    def command(self, command, *params):
        p = list(params) + [0.0] * (7 - len(params))
        self.conn.mav.command_long_send(1, 1, command, 0, *p)

    def close(self):
        self.conn.close()


def _garbage(ports, stop):
    rng = np.random.default_rng(1)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        while not stop.is_set():
            for port in ports:
                junk = bytes(rng.integers(0, 256, int(rng.integers(1, 300)), dtype=np.uint8))
                if rng.random() < 0.3:  # a MAVLink 2 start byte and a plausible header, then nonsense
                    junk = bytes([0xFD, 9, 0, 0, 7, 1, 1, 0, 0, 0]) + junk
                s.sendto(junk, ("127.0.0.1", port))
            time.sleep(0.02)


def _flight(out):
    with open(out / "flight.json") as f:
        return json.load(f)


# ---- flights ---------------------------------------------------------------------------------------
def test_policy_flight_with_garbage_then_ctrl_c_lands_and_disarms(vehicle, quad_run, tmp_path):
    out = tmp_path / "flight"
    proc = _bridge(vehicle, out, "--run", quad_run, "--goal", "0.4,0,-0.3", "--eval-adviser", "1.3,0.1,0.1")
    stop = threading.Event()
    try:
        _wait_for(proc, "flight_start", 90)
        thrower = threading.Thread(target=_garbage, args=([vehicle.port, vehicle.local_port], stop))
        thrower.start()
        time.sleep(4.0)
        stop.set()
        thrower.join()
        time.sleep(1.0)
        proc.send_signal(signal.SIGINT)
        out_text, err_text = proc.communicate(timeout=60)
    finally:
        stop.set()
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err_text[-3000:]
    summary = _flight(out)
    assert summary["message"] == "landed and disarmed"
    kinds = [e["event"] for e in summary["events"]]
    assert kinds.index("flight_start") < kinds.index("flight_end") < kinds.index("disarmed")
    assert [e for e in summary["events"] if e["event"] == "flight_end"][0]["why"] == "SIGINT"
    assert summary["messages"]["malformed"] > 0  # the garbage reached it and was dropped
    assert summary["flight_seconds"] > 4.0
    assert (out / "flight.png").stat().st_size > 10_000

    # OFFBOARD came after more than 1 s of setpoints, and the vehicle flew: armed, took off, landed
    events = vehicle.events()
    offboard = [e for e in events if e["event"] == "mode" and e["mode"] == "OFFBOARD"][-1]
    assert [e for e in events if e["event"] == "armed"][-1]["t"] >= offboard["t"]
    assert any(e["event"] == "message_interval" and e["message"] == "HIGHRES_IMU" and e["hz"] == 100 for e in events)

    # every flight tick ran the shipped policy on what the bridge logged
    import csv

    rows = [r for r in csv.DictReader(open(out / "flight.csv")) if r["phase"] == "flight" and r["fresh"] == "1"]
    assert len(rows) > 60
    flight_policy = policy_lib.load_policy(quad_run, 0, ADVISER)
    memory = flight_policy.initial_memory()
    for row in rows:
        obs = np.array([float(row[f"obs_{i}"]) for i in range(12)], np.float32)
        achieved = np.array([float(row[f"achieved_{a}"]) for a in "xyz"], np.float32)
        goal = np.array([float(row[f"goal_{a}"]) for a in "xyz"], np.float32)
        np.testing.assert_allclose(goal, frames.ned_to_sim([0.4, 0, -0.3]), atol=1e-6)
        action, synthetic, memory = flight_policy.act(memory, obs, achieved, goal)
        np.testing.assert_allclose(synthetic, [float(row[f"synthetic_{a}"]) for a in "xyz"], rtol=1e-4, atol=1e-4)
        np.testing.assert_allclose(np.clip(action, -1, 1), [float(row[f"action_{i}"]) for i in range(4)], atol=1e-4)


def test_an_adaptive_adviser_flies_and_its_ticks_replay(vehicle, quad_run, tmp_path):
    """fly takes any adviser spec: the adaptive PID flies, logs its spec, and every logged tick is
    what the shipped policy with that adviser computes from the logged telemetry."""
    import csv

    from aac_jax.advising.specs import parse_spec

    spec = "adaptive:1.3,0.1,0.1,0.1,3,2"
    out = tmp_path / "adaptive"
    proc = _bridge(vehicle, out, "--run", quad_run, "--goal", "0.3,0.2,-0.2", "--duration", "4", "--eval-adviser", spec)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err[-3000:]
    summary = _flight(out)
    assert summary["adviser"] == ["adaptive", 1.3, 0.1, 0.1, 0.1, 3.0, 2.0]
    rows = [r for r in csv.DictReader(open(out / "flight.csv")) if r["phase"] == "flight" and r["fresh"] == "1"]
    assert len(rows) > 40
    flight_policy = policy_lib.load_policy(quad_run, 0, parse_spec(spec))
    memory = flight_policy.initial_memory()
    for row in rows:
        obs = np.array([float(row[f"obs_{i}"]) for i in range(12)], np.float32)
        achieved = np.array([float(row[f"achieved_{a}"]) for a in "xyz"], np.float32)
        goal = np.array([float(row[f"goal_{a}"]) for a in "xyz"], np.float32)
        action, synthetic, memory = flight_policy.act(memory, obs, achieved, goal)
        np.testing.assert_allclose(synthetic, [float(row[f"synthetic_{a}"]) for a in "xyz"], rtol=1e-4, atol=1e-4)
    assert not np.allclose(np.asarray(memory.ki), 0.1)  # the integral gain adapted in flight


def test_unsigned_commands_are_rejected_when_signing_is_on(vehicle):
    assert vehicle.proc.poll() is None
    ground = GroundStation(vehicle.port)  # no key: unsigned
    try:
        ground.collect(1.5)
        ground.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        acks = ground.collect(1.5, {"COMMAND_ACK"})
        assert acks == []  # refused before it was read: no ACK
        assert ground.mode()[1] is False  # still disarmed
    finally:
        ground.close()
    signed = GroundStation(vehicle.port, KEY)
    try:
        signed.collect(1.0)
        signed.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAVLINK_MSG_ID_HIGHRES_IMU, 20_000)
        acks = signed.collect(1.5, {"COMMAND_ACK"})
        assert [(a.command, a.result) for a in acks] == [
            (mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAV_RESULT_ACCEPTED)
        ]
    finally:
        signed.close()


def test_offboard_refused_under_2_hz_then_accepted(vehicle):
    ground = GroundStation(vehicle.port, KEY)
    env = envs.make("quadcopter")
    hold = policy_lib.hold_target(env)

    def stream(rate, seconds):
        end = time.time() + seconds
        while time.time() < end:
            ground.conn.mav.set_attitude_target_send(0, 1, 1, 7, [float(x) for x in hold.q], 0, 0, 0, hold.thrust)
            ground.collect(1.0 / rate)

    def set_offboard():
        ground.command(mavlink.MAV_CMD_DO_SET_MODE, 1, link.MAIN_OFFBOARD)
        acks = ground.collect(0.5, {"COMMAND_ACK"})
        return [a.result for a in acks if a.command == mavlink.MAV_CMD_DO_SET_MODE]

    try:
        ground.collect(1.2)  # past the failsafe's 1 s, should an earlier test have left a stream
        stream(1.5, 3.0)
        assert set_offboard() == [mavlink.MAV_RESULT_TEMPORARILY_REJECTED]
        stream(10.0, 1.5)
        assert set_offboard() == [mavlink.MAV_RESULT_ACCEPTED]
        ground.command(mavlink.MAV_CMD_DO_SET_MODE, 1, link.MAIN_POSCTL)
        ground.collect(0.5)
    finally:
        ground.close()


def test_killed_bridge_triggers_the_failsafe(vehicle, quad_run, tmp_path):
    proc = _bridge(vehicle, tmp_path / "killed", "--run", quad_run, "--goal", "0,0,-0.5")
    try:
        _wait_for(proc, "flight_start", 90)
        time.sleep(1.0)
    finally:
        proc.kill()
        proc.wait()
    ground = GroundStation(vehicle.port, KEY)
    try:
        texts = ground.collect(3.0, {"STATUSTEXT"})
        assert any("Failsafe" in t.text for t in texts), [t.text for t in texts]
        assert any(e["mode"] == "AUTO.LAND" and e["why"].startswith("failsafe") for e in vehicle.events("mode"))
        deadline = time.time() + 30
        while not (ground.heartbeats and ground.mode()[1] is False):
            assert time.time() < deadline, "the vehicle did not land and disarm itself"
            ground.collect(0.5)
        assert vehicle.events("disarmed")[-1]["why"] == "landed"  # auto-disarm on the ground
    finally:
        ground.close()


def test_velocity_mode_holds_the_commanded_velocity(vehicle, tmp_path):
    out = tmp_path / "velocity"
    proc = _bridge(
        vehicle, out, "--mode", "velocity", "--goal", "0.5,-0.3,-0.4", "--duration", "6", "--steady-window", "2"
    )
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err[-3000:]
    summary = _flight(out)
    assert summary["steady_state_error"] < 0.1, summary["steady_state_error"]  # PX4-like loop: +-0.05 m/s wobble
    np.testing.assert_allclose(summary["final_velocity_sim"], frames.ned_to_sim([0.5, -0.3, -0.4]), atol=0.15)


def test_stale_telemetry_holds_then_stops(vehicle, quad_run, tmp_path):
    out = tmp_path / "stale"
    proc = _bridge(vehicle, out, "--run", quad_run, "--goal", "0,0,-0.5", "--hold-limit", "1.0")
    ground = None
    try:
        _wait_for(proc, "flight_start", 90)
        time.sleep(1.0)
        ground = GroundStation(link.free_port(), KEY)  # its own port: it reaches the vehicle directly
        for name in ("ATTITUDE", "LOCAL_POSITION_NED", "HIGHRES_IMU"):  # the vehicle stops reporting
            msg = ground.conn.mav.command_long_encode(
                1,
                1,
                mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
                0,
                getattr(mavlink, f"MAVLINK_MSG_ID_{name}"),
                -1,
                0,
                0,
                0,
                0,
                0,
            )
            ground.conn.port.sendto(msg.pack(ground.conn.mav), ("127.0.0.1", vehicle.local_port))
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
        if ground is not None:
            ground.close()
    assert proc.returncode == 3, err[-3000:]
    summary = _flight(out)
    assert summary["counts"]["hold_stale"] >= 10
    assert "telemetry stale" in summary["message"]
    import csv

    rows = list(csv.DictReader(open(out / "flight.csv")))
    held = [r for r in rows if r["phase"] == "flight" and r["fresh"] == "0"]
    assert held and all(float(r["q_w"]) == 1.0 and float(r["thrust"]) == pytest.approx(1 / 3, abs=1e-6) for r in held)
    # put the vehicle back: telemetry at the defaults again, and landed
    ground = GroundStation(vehicle.port, KEY)
    try:
        for name in ("ATTITUDE", "LOCAL_POSITION_NED", "HIGHRES_IMU"):
            ground.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, getattr(mavlink, f"MAVLINK_MSG_ID_{name}"), 0)
        ground.collect(5.0)
    finally:
        ground.close()


def test_bad_fly_input_fails_cleanly(cli, cli_in_process, tmp_path, quad_run):
    refused = cli_in_process("fly", "--goal", "1,2", "--run", quad_run)
    assert refused.returncode == 2 and "--goal must be three" in refused.stderr
    refused = cli_in_process("fly", "--goal", "0,0,0", "--out", str(tmp_path / "x"))
    assert refused.returncode == 2 and "pass --run" in refused.stderr
    refused = cli_in_process(
        "fly", "--goal", "0,0,0", "--mode", "velocity", "--cell", "1", "--out", str(tmp_path / "x")
    )
    assert refused.returncode == 2 and "--cell must be in" in refused.stderr and "without --run" in refused.stderr
    assert not (tmp_path / "x").exists()
    port = link.free_port()
    proc = cli(
        "fly",
        "--goal",
        "0,0,0",
        "--run",
        quad_run,
        "--connect",
        f"udpin:127.0.0.1:{port}",
        "--heartbeat-timeout",
        "1",
        "--out",
        str(tmp_path / "nobody"),
    )
    assert proc.returncode == 4 and "no heartbeat" in proc.stderr
    nobody = tmp_path / "nobody"

    def refuse(constant):
        raise AssertionError(f"flight.json holds {constant}, which is not JSON")

    summary = json.loads((nobody / "flight.json").read_text(), parse_constant=refuse)
    assert summary["steady_state_error"] is None
    listed = proc.stdout.split("wrote ", 1)[1]
    for name in ("flight.csv", "flight.json", "flight.png"):
        assert (name in listed) == (nobody / name).is_file(), (name, listed)
    out = tmp_path / "never"
    proc = cli(
        "fly", "--goal", "0,0,0", "--run", quad_run, "--connect", "nonsense", "--out", str(out)
    )  # a real process
    assert proc.returncode == 2 and "is not a MAVLink address" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and not out.exists()
    for bad in ("udpin:127.0.0.1:notaport", "udpin:127.0.0.1", "tcp::14540", "udpout:h:70000"):
        refused = cli_in_process("fly", "--goal", "0,0,0", "--run", quad_run, "--connect", bad, "--out", str(out))
        assert refused.returncode == 2 and "is not a MAVLink address" in refused.stderr, (bad, refused.stderr)
        assert len(refused.stderr.strip().splitlines()) == 1 and not out.exists()


def test_link_lost_exits_nonzero_and_the_vehicle_counted_what_it_refused(vehicle, quad_run, tmp_path):
    out = tmp_path / "lost"
    proc = _bridge(vehicle, out, "--run", quad_run, "--goal", "0,0,-0.5", "--takeoff", "1.0", "--link-timeout", "1.5")
    try:
        _wait_for(proc, "flight_start", 90)
        summary = vehicle.stop()  # the vehicle goes away mid-flight
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 4, err[-3000:]
    assert "link lost: no heartbeat" in err
    assert any(e["event"] == "airborne" for e in _flight(out)["events"])  # it took off before OFFBOARD
    assert summary["messages"]["malformed"] > 0  # the garbage of the first flight
    assert summary["messages"]["rejected_unsigned"] > 0  # the unsigned ARM
    assert summary["failsafes"] >= 1


# ---- the bridge's limits, without a vehicle --------------------------------------------------------
class _Recorder:
    def __init__(self):
        self.sent = []

    def __getattr__(self, name):
        return lambda *args: self.sent.append((name, args))


class _Conn:
    def __init__(self):
        self.mav = _Recorder()


class _FixedPolicy:
    """Stands in for the actor: returns a set action, so the bridge's handling of it is what is tested."""

    adviser, label = None, "fixed"

    def __init__(self, action):
        self.action = np.asarray(action, np.float32)

    def initial_memory(self):
        return adviser_lib.PIDState(integral=np.zeros(3, np.float32), filtered=np.zeros(3, np.float32))

    def act(self, memory, observation, achieved, goal):
        return self.action, achieved - goal, memory


@pytest.mark.parametrize(
    "action, expect",
    [([np.nan, 0, 0, 0], "hold"), ([2.0, -3.0, 0.5, 0.0], "clipped"), ([0.2, 0.1, -0.1, 0.0], "as is")],
)
def test_bridge_clips_actions_and_holds_on_nan(tmp_path, action, expect):
    from aac_jax.deploy import bridge as bridge_lib
    from aac_jax.deploy.flight_log import FlightLog

    env = envs.make("quadcopter")
    conn = _Conn()
    bridge = bridge_lib.Bridge(
        conn,
        link.Counters(),
        bridge_lib.FlyOptions(goal_ned=(0.5, 0.0, 0.0)),
        env,
        _FixedPolicy(action),
        FlightLog(str(tmp_path / "log")),
    )
    bridge.vehicle = (1, 1)
    telemetry = frames.Telemetry(
        np.zeros(3), np.array([0.1, 0.0, 0.0]), np.zeros(3), np.zeros(3), np.array([0, 0, -9.8])
    )
    row = bridge.control("flight", telemetry, True)
    ((name, args),) = conn.mav.sent
    assert name == "set_attitude_target_send"
    q, thrust = np.array(args[4]), args[8]
    if expect == "hold":
        assert bridge.counts["hold_nan"] == 1 and row["hold"] == 1
        np.testing.assert_allclose(q, [1, 0, 0, 0])
        assert thrust == pytest.approx(policy_lib.default_hover_thrust(env))
        return
    clipped = np.clip(action, -1, 1)
    target = policy_lib.attitude_target(policy_lib.setpoint_of_action(clipped, env.config), 0.0, env)
    np.testing.assert_allclose(q, target.q, atol=1e-7)
    assert thrust == pytest.approx(target.thrust)
    assert bridge.counts["clipped"] == (expect == "clipped")
    np.testing.assert_allclose([row[f"action_{i}"] for i in range(4)], clipped)


def test_sim_vehicle_takes_env_settings_and_refuses_bad_ones(cli, cli_in_process):
    proc = cli("sim-vehicle", "--listen", "udpout:localhost", "--duration", "1")
    assert proc.returncode == 2 and "is not a MAVLink address" in proc.stderr and "serial" not in proc.stderr
    proc = cli_in_process("sim-vehicle", "--env-set", "mass=-1", "--duration", "1")
    assert proc.returncode == 2 and "quadcopter: mass must be > 0, got -1" in proc.stderr
    from aac_jax.deploy.commands import _env_of

    assert _env_of(None, "paper", (("mass", 0.65),)).constants.mass == pytest.approx(0.65)


# ---- the vehicle's loops, in process ----------------------------------------------------------------
def _offboard_vehicle(config=None):
    from aac_jax.deploy import vehicle as vehicle_lib

    v = vehicle_lib.SimVehicle(envs.make("quadcopter"), _Conn(), link.Counters(), config or vehicle_lib.VehicleConfig())
    v.warm_up()
    v.armed, v.on_ground = True, False
    v.phys = v._put(v.env.physics_in_hover())
    v.main_mode, v.sub_mode = link.MAIN_OFFBOARD, 0
    v.last_setpoint = v.time = 0.0
    v.setpoint = ("velocity", np.array([0.4, -0.2, 0.1]))
    return v


def test_the_vehicle_compiles_its_loop_once_before_it_runs():
    # a compile inside the real-time loop stalls the heartbeat (3 s under load: "link lost")
    import io
    import logging

    v = _offboard_vehicle()
    log = io.StringIO()
    handler = logging.StreamHandler(log)
    logging.getLogger("jax").addHandler(handler)
    try:
        with jax.log_compiles():
            for chunk in range(120):
                v.last_setpoint = v.time
                if chunk == 60:  # a policy's attitude setpoint: the other mixer
                    v.setpoint = ("attitude", (0.05, 0.0, 0.0), 5.0)
                v.advance()
    finally:
        logging.getLogger("jax").removeHandler(handler)
    assert "Compiling" not in log.getvalue(), log.getvalue()[-2000:]


def test_the_matched_velocity_loop_acts_at_the_policy_rate_on_the_telemetry_it_sent():
    from aac_jax.deploy import vehicle as vehicle_lib

    held = _offboard_vehicle(vehicle_lib.VehicleConfig(velocity_loop_period=0.05, velocity_from_telemetry=True))
    fast = _offboard_vehicle()
    changes = {"held": 0, "fast": 0}
    for name, v in (("held", held), ("fast", fast)):
        last = None
        for _ in range(40):  # 0.2 s of 5 ms chunks
            v.last_setpoint = v.time
            v.advance()
            changes[name] += last is not None and not np.array_equal(last, v.volts)
            last = v.volts.copy()
    # output held 0.05 s (10 chunks): it changes 3 times in 0.2 s; the fast loop every chunk
    assert changes["held"] == 3 and changes["fast"] >= 35
    # it reads what LOCAL_POSITION_NED carried (float32 NED), not the true state
    sent = frames.ned_to_sim(np.asarray(frames.sim_to_ned(np.asarray(held.phys.data.qvel[:3])), np.float32))
    np.testing.assert_allclose(held.sent_velocity, sent, atol=0.05)  # sent at most one telemetry period ago
    held.sent_velocity = held.sent_velocity + np.array([0.3, 0.0, 0.0])
    fast.phys, fast.velocity_integral = held.phys, held.velocity_integral.copy()
    fast.time, fast.last_velocity_update = held.time, held.last_velocity_update
    assert held.velocity_loop(held.setpoint[1]) != fast.velocity_loop(fast.setpoint[1])


def test_physics_in_hover_carries_the_weight():
    env = envs.make("quadcopter")
    phys = env.physics_in_hover()
    thrust = 4 * env.config.thrust_coeffs[0] * float(phys.rotor_speed[0]) ** 2
    assert thrust == pytest.approx(env.constants.mass * env.config.gravity, rel=1e-5)
    np.testing.assert_array_equal(np.asarray(phys.data.qvel), 0.0)


@pytest.mark.realtime
def test_with_every_core_busy_the_vehicle_keeps_the_wall_clock(tmp_path):
    """A 10 s velocity flight beside one CPU-bound process per core: the vehicle's simulated time
    stays within 50 ms of the wall clock (it integrates the chunks a late tick missed), so its
    offboard-loss timer runs on real time; and the bridge's stream kept the vehicle in OFFBOARD.
    The load starts once the vehicle is up (its start-up compiles; no MAVLink peer waits on it
    yet), before the bridge starts: the bridge's start, its prestream and the flight run under it."""
    from helpers import cpu_load

    v = Vehicle(tmp_path, link.free_port())
    try:
        with cpu_load(seconds=120):
            proc = _bridge(v, tmp_path / "flight", "--mode", "velocity", "--goal", "0.3,0,-0.2", "--duration", "10")
            _, err = proc.communicate(timeout=120)
            summary = v.stop()
    finally:
        if v.proc.poll() is None:
            v.proc.kill()
    print(
        f"\nunder load: {summary['sim_time_s']:.1f} s simulated; the simulated time at most "
        f"{1e3 * summary['worst_lag_offboard_s']:.1f} ms behind the wall clock during the flight "
        f"({1e3 * summary['worst_lag_s']:.1f} ms over the vehicle's whole run, start-up included); "
        f"{summary['overruns']} late iterations caught up, {summary['failsafes']} failsafes, {summary['priority']}"
    )
    assert proc.returncode == 0, err[-3000:]
    assert summary["worst_lag_offboard_s"] <= 0.05 and summary["failsafes"] == 0
    flight = _flight(tmp_path / "flight")
    assert flight["flight_seconds"] > 9 and flight["exit_code"] == 0


def test_the_signing_clock_keeps_up_with_the_wall_clock():
    """pymavlink adds one 10-us tick per signed message, so a vehicle that waited a minute before a
    bridge connected sent timestamps a minute old, and the bridge refused them all as replays."""
    conn = link.connect("udpout:127.0.0.1:9", 1, 1, KEY, link.Counters())
    try:
        conn.mav.signing.timestamp -= 100_000 * 120  # two minutes behind, as after a long quiet spell
        link.keep_signing_clock(conn)
        now = int((time.time() - link.SIGNING_EPOCH) * 100_000)
        assert abs(conn.mav.signing.timestamp - now) < 100_000
    finally:
        conn.close()


def test_a_garbage_datagram_cannot_swallow_the_real_ones_after_it():
    """Real UDP sockets: signed heartbeats, each right behind a garbage datagram (the flights'
    garbage: random bytes, some behind a plausible MAVLink 2 header).  Every heartbeat is received
    and every garbage datagram is counted; pymavlink's own loop, one byte stream across
    datagrams, lost about half of them (and a flight its link)."""
    port = link.free_port()
    counters = link.Counters()
    rx = link.connect(f"udpin:127.0.0.1:{port}", 255, 190, KEY, counters)
    tx = link.connect(f"udpout:127.0.0.1:{port}", 1, 1, KEY, link.Counters())
    rng = np.random.default_rng(1)
    got, sent = 0, 60
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as junk_socket:
            for _ in range(sent):
                junk = bytes(rng.integers(0, 256, int(rng.integers(1, 300)), dtype=np.uint8))
                if rng.random() < 0.5:
                    junk = bytes([0xFD, 9, 0, 0, 7, 1, 1, 0, 0, 0]) + junk
                junk_socket.sendto(junk, ("127.0.0.1", port))
                link.send_heartbeat(tx, 2, 12, 0, 0, 4)
                time.sleep(0.002)
                messages = link.receive(rx, counters)
                got += sum(m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 1 for m in messages)
            time.sleep(0.05)
            got += sum(m.get_type() == "HEARTBEAT" for m in link.receive(rx, counters))
    finally:
        rx.close()
        tx.close()
    assert got == sent, (got, counters.by_reason)
    assert counters.malformed >= sent  # each garbage datagram was seen and counted
