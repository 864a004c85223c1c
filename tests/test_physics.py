"""The MuJoCo plant: each test targets one modelling error (actuator, geometry, contacts, bookkeeping)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from gptd3.robot import physics
from gptd3.robot.mjcf import RobotBuild, SimSettings, default_settings, nominal_robot
from gptd3.robot.physics import PhysicsTeam, hold_measurement, step_response

SIM = default_settings()
CASTERS = dataclasses.replace(SIM, chassis="casters")
"""The earlier runs' chassis, whose body does not rock about its axle: the tests of the tyres' and the motors'
steady behaviour use it (tests/test_chassis.py measures the rocking of the default Webots body)."""
NOM = nominal_robot()
R = SIM.wheel_radius_m
DT = 0.01


def steady_wheel_speed(u: float, build: RobotBuild = NOM, sim: SimSettings = SIM) -> float:
    """The actuator model's no-load steady wheel speed (rad/s) for command u (left wheel's parameters)."""
    kv, damping, friction = sim.motor_kv_nm_s, sim.back_emf_nm_s, build.wheel_friction_nm[0]
    return max(kv * build.motor_strength[0] * u - friction, 0.0) / (kv + damping)


def drive(build: RobotBuild, u: tuple[float, float], seconds: float, sim: SimSettings = SIM) -> PhysicsTeam:
    team = PhysicsTeam([build], sim)
    team.step(np.array([u], dtype=float), round(seconds / DT), DT)
    return team


def forward_speeds(poses: np.ndarray) -> np.ndarray:
    """``(T - 1,)`` forward speed of one robot's ``(T, 3)`` pose track (finite differences, m/s)."""
    d = np.diff(poses[:, :2], axis=0) / DT
    th = (poses[1:, 2] + poses[:-1, 2]) / 2  # a step's chord lies along its mean heading
    return d[:, 0] * np.cos(th) + d[:, 1] * np.sin(th)


def sideways_speeds(poses: np.ndarray) -> np.ndarray:
    """``(T - 1,)`` velocity along the robot's own y axis (crab walk), m/s."""
    d = np.diff(poses[:, :2], axis=0) / DT
    th = (poses[1:, 2] + poses[:-1, 2]) / 2
    return -d[:, 0] * np.sin(th) + d[:, 1] * np.cos(th)


def time_to_90_percent(build: RobotBuild, u: float = 30.0, sim: SimSettings = SIM) -> float:
    poses = PhysicsTeam([build], sim).step(np.array([[u, u]]), 100, DT)[0]
    v = forward_speeds(np.vstack([np.zeros(3), poses]))
    return (int(np.argmax(v >= 0.9 * v[-1])) + 1) * DT


def test_scene_has_the_documented_bodies_and_mass():
    team = PhysicsTeam([NOM, dataclasses.replace(NOM, payload_kg=0.02)], SIM, leader=True)
    m = team.model
    names = {m.body(b).name for b in range(m.nbody)}
    assert {"r0", "r1", "leader", "r0_wl", "r0_wr"} <= names
    mass = [m.body_subtreemass[team._body[i]] for i in range(2)]
    assert mass[0] == pytest.approx(0.07, abs=0.002)  # the Khepera I's ~70 g
    assert mass[1] - mass[0] == pytest.approx(0.02)


def test_straight_command_reaches_the_actuator_models_speed():
    team = drive(NOM, (30.0, 30.0), 1.0)
    expected = R * steady_wheel_speed(30.0)
    assert team.twist()[0, 0] == pytest.approx(expected, rel=0.05)
    assert team.twist()[0, 0] == pytest.approx(expected, rel=0.01)  # tyres barely sink, so nearly exact
    assert team.wheel_speeds()[0] == pytest.approx([steady_wheel_speed(30.0)] * 2, rel=0.01)
    assert abs(team.twist()[0, 1]) < 1e-3


def test_wheel_directions_left_is_plus_y_and_positive_drives_forward():
    fwd = PhysicsTeam([NOM], SIM)
    fwd.reset(np.array([[0.0, 0.0, np.pi / 2]]))
    p = fwd.step(np.array([[20.0, 20.0]]), 50, DT)[0, -1]
    assert p[1] > 0.05 and abs(p[0]) < 1e-3  # heading +y, so it moves along +y
    left_turn = drive(NOM, (0.0, 30.0), 0.5)  # right wheel faster: turns left (counter-clockwise)
    assert left_turn.twist()[0, 1] > 1.0
    assert left_turn.wheel_speeds()[0, 1] > 20 and abs(left_turn.wheel_speeds()[0, 0]) < 1.0


def test_spin_turns_in_place():
    team = PhysicsTeam([NOM], SIM)
    poses = team.step(np.array([[-30.0, 30.0]]), 300, DT)[0]
    revolutions = poses[-1, 2] / (2 * np.pi)
    assert revolutions > 3  # theta is unwrapped continuously
    drift = np.hypot(poses[:, 0], poses[:, 1]).max()
    assert drift / revolutions < 0.005
    nominal = R * 2 * steady_wheel_speed(30.0) / SIM.axle_length_m
    assert team.twist()[0, 1] == pytest.approx(nominal, rel=0.10)  # tyre scrub costs a few per cent


def test_straight_drive_of_one_metre_has_no_sideways_drift():
    poses = PhysicsTeam([NOM], SIM).step(np.array([[40.0, 40.0]]), 400, DT)[0]
    end = int(np.argmax(poses[:, 0] > 1.0))
    assert end > 0
    assert np.abs(poses[: end + 1, 1]).max() < 0.002
    assert np.abs(sideways_speeds(poses[: end + 1])).max() < 1e-3
    assert np.abs(poses[: end + 1, 2]).max() < 1e-3


def test_turning_has_no_crab_walk():
    """Soft tyre contacts (MuJoCo's default time constant) or wide tyres let a turning robot creep outward."""
    team = PhysicsTeam([NOM], CASTERS)
    poses = team.step(np.array([[20.0, 40.0]]), 200, DT)[0]
    v, omega = forward_speeds(poses)[-50:].mean(), team.twist()[0, 1]
    assert np.abs(sideways_speeds(poses)[-50:]).max() < 0.01 * v
    w = team.wheel_speeds()[0]
    assert v == pytest.approx(R * w.mean(), rel=0.01)
    assert omega == pytest.approx(R * (w[1] - w[0]) / SIM.axle_length_m, rel=0.03)


def test_sixty_seconds_of_random_commands_stay_finite_and_upright():
    builds = [
        NOM,
        dataclasses.replace(NOM, motor_strength=(0.7, 0.9), torque_limit_nm=(6e-4, 8e-4)),
        dataclasses.replace(NOM, wheel_friction_nm=(2e-4, 5e-5), tyre_radius_scale=(0.95, 1.0)),
        dataclasses.replace(NOM, payload_kg=0.05, torque_limit_nm=(3e-3, 3e-3), motor_strength=(1.1, 1.1)),
        dataclasses.replace(NOM, tyre_radius_scale=(1.05, 1.02), payload_kg=0.01),
    ]
    team = PhysicsTeam(builds, SIM)
    team.reset(np.c_[np.arange(5) * 2.0, np.zeros(5), np.linspace(-3, 3, 5)])  # too far apart to collide
    rng = np.random.default_rng(7)
    for _ in range(300):  # 300 holds of 0.2 s, beyond the limit to exercise the clipping too
        poses = team.step(rng.uniform(-60, 60, (5, 2)), 20, DT, rng=rng, noise_frac=0.05)
        assert np.isfinite(poses).all()
        assert team.upright().all()
        assert np.abs(team.wheel_speeds()).max() < 1.3 * SIM.wheel_limit_rad_s
    heights = team.data.xpos[team._body, 2]
    assert np.abs(heights).max() < 0.001  # on the floor: neither sunk nor jumping


def test_same_seed_same_trajectory_and_different_seeds_differ():
    cmd = np.array([[30.0, 20.0], [-10.0, 40.0]])

    def run(seed: int) -> np.ndarray:
        team = PhysicsTeam([NOM, NOM], SIM)
        team.reset(np.array([[0.0, 0.0, 0.0], [0.5, 0.0, 1.0]]))
        rng = np.random.default_rng(seed)
        return np.concatenate([team.step(cmd, 20, DT, rng=rng, noise_frac=0.1) for _ in range(5)], axis=1)

    a, b, c = run(3), run(3), run(4)
    assert np.array_equal(a, b)
    assert np.abs(a - c).max() > 1e-4


def test_noise_is_off_without_rng_or_fraction():
    def run(**kw) -> np.ndarray:
        return PhysicsTeam([NOM], SIM).step(np.array([[25.0, 35.0]]), 50, DT, **kw)

    clean = run()
    assert np.array_equal(clean, run(rng=np.random.default_rng(0), noise_frac=0.0))
    assert not np.array_equal(clean, run(rng=np.random.default_rng(0), noise_frac=0.05))


def test_actuator_noise_is_drawn_afresh_every_step():
    """Noise drawn once per call would give a constant (biased) speed within a hold instead of a jittery one."""

    def speeds(**kw) -> np.ndarray:
        poses = PhysicsTeam([NOM], CASTERS).step(np.array([[30.0, 30.0]]), 100, DT, **kw)[0]
        return forward_speeds(poses)[-50:]

    assert speeds().std() < 1e-6
    noisy = speeds(rng=np.random.default_rng(1), noise_frac=0.1)
    assert noisy.std() > 0.005 * noisy.mean()


def test_head_on_robots_stop_without_passing_through():
    team = PhysicsTeam([NOM, NOM], SIM)
    team.reset(np.array([[0.0, 0.0, 0.0], [0.12, 0.0, np.pi]]))
    pushing = []
    closest = np.inf
    for _ in range(40):
        poses = team.step(np.array([[45.0, 45.0], [45.0, 45.0]]), 2, DT)
        closest = min(closest, np.hypot(*(poses[0, :, :2] - poses[1, :, :2]).T).min())
        pushing.append(team.robot_contacts())
    assert closest > 2 * SIM.body_radius_m - 0.003
    # The stiff motors push hard enough that the pair slews sideways instead of stalling nose to nose, so
    # the contact comes and goes; neither robot gets past the other, and both stay upright.
    assert sum(c > 0 for c in pushing[-20:]) >= 10
    assert team.poses()[0, 0] < team.poses()[1, 0]
    assert team.upright().all()


def test_no_robot_contacts_when_apart():
    team = PhysicsTeam([NOM, NOM], SIM)
    team.reset(np.array([[0.0, 0.0, 0.0], [0.2, 0.0, 0.0]]))
    team.step(np.zeros((2, 2)), 5, DT)
    assert team.robot_contacts() == 0
    assert team.data.ncon > 0  # the floor contacts are there, and not counted


def test_reset_puts_robots_at_the_given_poses_at_rest():
    team = PhysicsTeam([NOM, NOM], SIM)
    team.step(np.array([[40.0, 10.0], [-30.0, 30.0]]), 50, DT)
    target = np.array([[0.3, -0.2, 7.0], [-0.1, 0.4, -2.0]])
    team.reset(target)
    np.testing.assert_allclose(team.poses(), target, atol=1e-12)
    assert np.abs(team.twist()).max() < 1e-12
    assert np.abs(team.wheel_speeds()).max() < 1e-12
    poses = team.step(np.zeros((2, 2)), 50, DT)  # no drop, no roll-off after release
    np.testing.assert_allclose(poses[:, -1], target, atol=1e-4)
    assert np.abs(team.twist()).max() < 1e-3
    assert np.abs(team.data.xpos[team._body, 2]).max() < 5e-4


def test_commands_are_clipped_to_the_wheel_limit():
    over = drive(NOM, (80.0, 80.0), 0.5).poses()
    at = drive(NOM, (SIM.wheel_limit_rad_s, SIM.wheel_limit_rad_s), 0.5).poses()
    np.testing.assert_allclose(over, at, atol=1e-12)


def test_dead_zone_from_wheel_friction():
    inside = drive(NOM, (0.5, 0.5), 1.0)  # half the 1 rad/s dead zone
    assert np.abs(inside.wheel_speeds()).max() < 0.05
    outside = drive(NOM, (5.0, 5.0), 1.0)
    assert outside.wheel_speeds()[0] == pytest.approx([steady_wheel_speed(5.0)] * 2, rel=0.02)


SLOW_SIM = dataclasses.replace(SIM, motor_kv_nm_s=SIM.motor_kv_nm_s / 10, back_emf_nm_s=SIM.back_emf_nm_s / 10)
SLOW = dataclasses.replace(
    NOM, torque_limit_nm=tuple(t / 5 for t in NOM.torque_limit_nm), wheel_friction_nm=(1e-4, 1e-4)
)
"""The torque-limited motors of earlier runs (the factors of gptd3.robot.plant.TORQUE_LIMITED)."""


def test_webots_motors_reach_the_command_within_the_paper_s_bounds():
    """The paper's robot: a 0 -> 40 rad/s step in <= 0.05 s, a full reversal in <= 0.1 s, without the
    wheels leaving the floor at rest, at the same steady speed as the torque-limited motors."""
    fast, slow = step_response(NOM, SIM), step_response(SLOW, SLOW_SIM)
    assert fast.rise_s <= 0.05 and fast.reversal_s <= 0.1
    assert slow.rise_s >= 0.1 and slow.reversal_s >= 0.2  # torque, not traction, limits these
    assert fast.steady_m_s == pytest.approx(R * steady_wheel_speed(40.0), rel=0.01)
    # The same steady speed, on the chassis that does not rock (the Webots body's instantaneous speed wobbles).
    still, still_slow = (
        step_response(NOM, CASTERS),
        step_response(SLOW, dataclasses.replace(SLOW_SIM, chassis="casters")),
    )
    assert still.steady_m_s == pytest.approx(still_slow.steady_m_s, rel=0.001)


def test_weaker_motor_gives_a_proportionally_lower_speed():
    weak = dataclasses.replace(NOM, motor_strength=(0.7, 0.7))
    ratio = drive(weak, (30.0, 30.0), 1.0).twist()[0, 0] / drive(NOM, (30.0, 30.0), 1.0).twist()[0, 0]
    assert ratio == pytest.approx(steady_wheel_speed(30.0, weak) / steady_wheel_speed(30.0), rel=0.02)
    one_weak = drive(dataclasses.replace(NOM, motor_strength=(0.8, 1.0)), (30.0, 30.0), 1.0)
    assert one_weak.twist()[0, 1] > 0.2  # a weak left motor curves the robot to the left


def test_larger_tyre_radius_gives_a_larger_speed():
    big = dataclasses.replace(NOM, tyre_radius_scale=(1.05, 1.05))
    ratio = drive(big, (30.0, 30.0), 1.0).twist()[0, 0] / drive(NOM, (30.0, 30.0), 1.0).twist()[0, 0]
    assert ratio == pytest.approx(1.05, rel=0.01)


def test_payload_slows_the_acceleration():
    """Traction grows with the weight, so payload slows the traction-limited start only a little and the
    torque-limited start a lot."""
    heavy = dataclasses.replace(NOM, payload_kg=0.07)
    t_nominal, t_loaded = time_to_90_percent(NOM), time_to_90_percent(heavy)
    assert t_nominal < t_loaded <= t_nominal + 0.02
    slow_heavy = dataclasses.replace(SLOW, payload_kg=0.07)
    assert time_to_90_percent(slow_heavy, sim=SLOW_SIM) >= time_to_90_percent(SLOW, sim=SLOW_SIM) + 0.03
    loaded = drive(dataclasses.replace(NOM, payload_kg=0.07), (30.0, 30.0), 1.0)
    assert loaded.twist()[0, 0] == pytest.approx(R * steady_wheel_speed(30.0), rel=0.02)


def test_slippery_floor_slows_the_acceleration():
    slippery = dataclasses.replace(SIM, floor_friction_scale=0.15)
    assert time_to_90_percent(NOM, 50.0, slippery) >= time_to_90_percent(NOM, 50.0) + 0.03


def test_hold_measurement_of_a_constant_velocity_arc():
    v, omega, t = 0.2, 3.0, 20
    time = np.arange(1, t + 1) * DT
    theta0 = 0.7
    arc = np.stack(
        [
            v / omega * (np.sin(theta0 + omega * time) - np.sin(theta0)),
            -v / omega * (np.cos(theta0 + omega * time) - np.cos(theta0)),
            theta0 + omega * time,
        ],
        axis=-1,
    )
    straight = np.c_[0.1 * time, np.zeros(t), np.zeros(t)]
    transient = arc.copy()
    transient[: t // 2 - 1] += 0.05  # the first half is ignored
    v_hat, omega_hat = hold_measurement(np.stack([arc, straight, transient]), DT)
    np.testing.assert_allclose(v_hat, [v, 0.1, v], rtol=1e-9)
    np.testing.assert_allclose(omega_hat, [omega, 0.0, omega], atol=1e-9)


def test_hold_measurement_of_the_plant_matches_its_twist():
    team = PhysicsTeam([NOM], SIM)
    team.step(np.array([[15.0, 35.0]]), 30, DT)
    v, omega = hold_measurement(team.step(np.array([[15.0, 35.0]]), 20, DT), DT)
    assert v[0] == pytest.approx(team.twist()[0, 0], rel=0.01)
    assert omega[0] == pytest.approx(team.twist()[0, 1], rel=0.01)


def test_leader_moves_where_leader_xy_says_and_pushes_followers():
    heading = 0.3
    along = np.array([np.cos(heading), np.sin(heading)])
    team = PhysicsTeam([NOM], SIM, leader=True)
    team.reset(np.array([[*(0.15 * along), heading]]), leader_pose=np.array([0.0, 0.0, 0.0]))
    path = np.linspace(0.002, 0.3, 150)[:, None] * along  # 0.2 m/s straight through the follower
    touched, closest = 0, np.inf
    for k in range(0, 150, 10):
        poses = team.step(np.zeros((1, 2)), 10, DT, leader_xy=path[k : k + 10])
        np.testing.assert_allclose(team.leader_pose()[:2], path[k + 9], atol=1e-12)
        closest = min(closest, np.hypot(*(poses[0, :, :2] - path[k : k + 10]).T).min())
        touched = max(touched, team.robot_contacts())
    assert team.leader_pose()[2] == pytest.approx(heading, abs=1e-9)  # heads along its motion
    assert touched > 0
    assert closest > 2 * SIM.body_radius_m - 0.003  # pushed ahead, not passed through
    # Its servo holds the wheels at the zero command, so the follower skids and turns off the leader's nose
    # rather than rolling straight ahead; it is still carried well forward.
    assert team.poses()[0, :2] @ along > 0.15 + 0.1
    assert team.upright().all()


def test_bad_arguments_are_refused():
    team = PhysicsTeam([NOM], SIM)
    with pytest.raises(ValueError, match="whole number"):
        team.step(np.zeros((1, 2)), 1, 0.003)
    with pytest.raises(ValueError, match="shape"):
        team.step(np.zeros((2, 2)), 1, DT)
    with pytest.raises(ValueError, match="leader"):
        team.step(np.zeros((1, 2)), 1, DT, leader_xy=np.zeros((1, 2)))
    with pytest.raises(ValueError, match="shape"):
        team.reset(np.zeros((3, 3)))


def test_step_cost_is_the_mean_timed_control_step_in_microseconds(monkeypatch):
    """On a fake clock where the warm-up step takes 1 s and every later control step 3 ms, the cost is
    3000 us: the warm-up is left out, the time is divided by the timed steps, and each step is one
    control period (20 physics steps of 0.01 s) of new commands, seeded, within the wheel limit, for
    robots reset 1 m apart."""
    clock = {"t": 100.0}
    resets, steps = [], []
    real_reset, real_step = PhysicsTeam.reset, PhysicsTeam.step

    def reset(self, poses, *args, **kw):
        resets.append(np.array(poses, dtype=float))
        return real_reset(self, poses, *args, **kw)

    def step(self, cmds, n_steps, dt, *args, **kw):
        steps.append((np.array(cmds, dtype=float), n_steps, dt))
        clock["t"] += 1.0 if len(steps) == 1 else 0.003
        return real_step(self, cmds, n_steps, dt, *args, **kw)

    monkeypatch.setattr(PhysicsTeam, "reset", reset)
    monkeypatch.setattr(PhysicsTeam, "step", step)
    monkeypatch.setattr(physics, "time", type("FakeTime", (), {"perf_counter": staticmethod(lambda: clock["t"])}))

    assert physics.step_cost_us(n_robots=3, control_steps=4, seed=1) == pytest.approx(3000.0)
    assert len(steps) == 5  # one warm-up step, then the 4 timed ones
    assert all(n == 20 and dt == 0.01 for _, n, dt in steps)
    cmds = np.stack([c for c, _, _ in steps])
    assert cmds.shape == (5, 3, 2) and np.abs(cmds).max() <= SIM.wheel_limit_rad_s
    assert len({c.tobytes() for c in cmds}) == 5  # new commands every control step
    # the last reset before stepping (the constructor's own comes first): 1 m apart, no robot-robot contacts
    np.testing.assert_array_equal(resets[-1], [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]])
    first = cmds.copy()
    steps.clear()
    physics.step_cost_us(n_robots=3, control_steps=4, seed=1)
    np.testing.assert_array_equal(np.stack([c for c, _, _ in steps]), first)  # the seed fixes the commands
