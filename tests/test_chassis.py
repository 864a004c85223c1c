"""The two chassis builds (plant.chassis): Webots' Khepera1 body hanging below its axle, and the casters."""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import pytest

from gptd3.robot import mjcf
from gptd3.robot.mjcf import default_settings, nominal_robot
from gptd3.robot.physics import PhysicsTeam, command_loads, step_response

WEBOTS = default_settings()
CASTERS = dataclasses.replace(WEBOTS, chassis="casters")
NOM = nominal_robot()


def geom_names(team: PhysicsTeam) -> set[str]:
    return {team.model.geom(g).name for g in range(team.model.ngeom)}


def test_the_default_chassis_is_webots_without_casters():
    assert WEBOTS.chassis == "webots"
    names = geom_names(PhysicsTeam([NOM], WEBOTS))
    assert not {n for n in names if "caster" in n or "ballast" in n}
    assert {"r0_chassis", "r0_tl", "r0_tr"} <= names
    assert {"r0_caster_f", "r0_caster_b", "r0_ballast"} <= geom_names(PhysicsTeam([NOM], CASTERS))


def test_webots_body_is_webots_cylinder_with_its_centre_of_mass_below_the_axle():
    team = PhysicsTeam([NOM, dataclasses.replace(NOM, payload_kg=0.02)], WEBOTS)
    m, d = team.model, team.data
    g = m.geom("r0_chassis")
    assert g.size[:2] == pytest.approx([0.0285, 0.01])
    assert d.geom_xpos[g.id][2] - g.size[1] == pytest.approx(0.002)  # bottom 2 mm above the floor
    body = m.body("r0")
    assert m.body_ipos[body.id][2] == pytest.approx(0.005)  # Webots' centerOfMass
    assert m.body_ipos[body.id][2] < WEBOTS.wheel_radius_m  # below the axle: the body hangs
    assert d.subtree_com[body.id][2] < WEBOTS.wheel_radius_m
    mass = [m.body_subtreemass[team._body[i]] for i in range(2)]
    assert mass[0] == pytest.approx(0.07)  # the real Khepera's 70 g, as the casters build
    assert mass[1] - mass[0] == pytest.approx(0.02)
    hinge = m.body("r0_wl").pos
    assert hinge == pytest.approx([0.0, 0.026, 0.0075])


def test_the_rim_touches_the_floor_only_after_about_four_degrees_of_pitch():
    r, zc, axle = mjcf.WEBOTS_BODY_RADIUS_M, mjcf.CHASSIS_CLEARANCE_M, WEBOTS.wheel_radius_m
    # The rim's bottom edge, (r, clearance - axle) from the axle, reaches the floor (-axle) at this pitch.
    b = axle - zc
    tip = math.degrees(math.asin(axle / math.hypot(r, b)) - math.atan2(b, r))
    assert 3.5 < tip < 4.5
    team = PhysicsTeam([NOM], WEBOTS)
    team.step(np.zeros((1, 2)), 50, 0.002)  # at rest: the tyres alone carry the robot
    chassis = team.model.geom("r0_chassis").id
    touching = [c for c in range(team.data.ncon) if chassis in (team.data.contact.geom1[c], team.data.contact.geom2[c])]
    assert not touching


def test_no_chassis_contact_at_rest_and_the_tyres_carry_the_weight():
    for sim in (WEBOTS, CASTERS):
        team = PhysicsTeam([NOM], sim)
        team.step(np.zeros((1, 2)), 100, 0.002)
        force, tyres = np.zeros(6), 0.0
        for c in range(team.data.ncon):
            names = {team.model.geom(int(g)).name for g in team.data.contact.geom[c]}
            if names & {"r0_tl", "r0_tr"}:
                mujoco.mj_contactForce(team.model, team.data, c, force)
                tyres += force[0]
        share = tyres / (0.07 * 9.81)
        assert share == pytest.approx(1.0 if sim.chassis == "webots" else 0.93, abs=0.03)


def test_bad_chassis_is_refused():
    with pytest.raises(ValueError, match="chassis: expected one of webots, casters"):
        dataclasses.replace(WEBOTS, chassis="skid")


def test_the_step_test_pitches_the_webots_body_onto_its_rim_and_not_the_casters_robot():
    webots, casters = step_response(NOM, WEBOTS, settle_s=0.3), step_response(NOM, CASTERS, settle_s=0.3)
    assert webots.peak_pitch_deg > 3.5  # to the rim, about 4 degrees
    assert casters.peak_pitch_deg < 2.0
    assert webots.rise_s <= 0.05 and webots.reversal_s <= 0.1


def test_random_command_loads_are_shares_of_the_static_load():
    cmds = np.random.default_rng(0).uniform(-50, 50, (10, 2))
    slow = dataclasses.replace(WEBOTS, motor_kv_nm_s=1e-4, back_emf_nm_s=2e-6)
    for sim in (WEBOTS, slow):
        out = command_loads(NOM, sim, cmds, 0.2)
        assert 0.0 <= out["unloaded_share"] <= 1.0 and out["min_tyre_load_static"] >= 0.0
    assert command_loads(NOM, WEBOTS, np.zeros((2, 2)), 0.2) == {
        "unloaded_share": 0.0,
        "min_tyre_load_static": pytest.approx(1.0, abs=0.01),
        "peak_pitch_deg": pytest.approx(0.0, abs=0.1),
    }
