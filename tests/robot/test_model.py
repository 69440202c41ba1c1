"""The Kuri model: generated files up to date, URDF and MJCF agree, dimensions match KURI.md."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest

from kuri_customizer.library.records import JOINT_MAX, JOINT_MIN, JOINT_NAMES, JOINT_VELOCITY_LIMIT
from kuri_customizer.robot import meshes, model_gen
from kuri_customizer.robot.model import mjcf_path, screen_pose, urdf_path


def attr(el: ET.Element, path: str, name: str) -> str:
    """Attribute ``name`` of the element at ``path`` under ``el`` (fails when either is absent)."""
    child = el.find(path)
    assert child is not None, path
    value = child.get(name)
    assert value is not None, f"{path}/@{name}"
    return value


@pytest.fixture(scope="module")
def mj():
    import mujoco

    m = mujoco.MjModel.from_xml_path(str(mjcf_path()))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    return mujoco, m, d


def test_committed_files_match_the_description() -> None:
    # 2e-4: tolerate last-digit rounding differences of another numpy/scipy build.
    assert model_gen.stale_files(atol=2e-4) == []


def test_stale_check_notices_a_changed_number(tmp_path) -> None:
    model_gen.write_model(tmp_path)
    assert model_gen.stale_files(tmp_path) == []
    urdf = tmp_path / "kuri.urdf"
    urdf.write_text(urdf.read_text().replace('upper="0.78"', 'upper="0.8"'))
    assert model_gen.stale_files(tmp_path, atol=2e-4) == ["kuri.urdf"]
    assert model_gen.main(["--check", "--out", str(tmp_path)]) == 1


def test_urdf_and_mjcf_agree_on_joints(mj) -> None:
    mujoco, m, d = mj
    root = ET.parse(urdf_path()).getroot()
    urdf_joints = {
        j.get("name", ""): j for j in root.findall("joint") if j.get("type") == "revolute"
    }
    assert sorted(urdf_joints) == sorted(JOINT_NAMES)
    assert [m.joint(i).name for i in range(m.njnt)] == list(JOINT_NAMES)
    assert [m.actuator(i).name for i in range(m.nu)] == list(JOINT_NAMES)
    import yourdfpy

    u = yourdfpy.URDF.load(str(urdf_path()), load_meshes=False, build_scene_graph=True)
    for i, name in enumerate(JOINT_NAMES):
        uj = urdf_joints[name]
        axis = np.array([float(x) for x in attr(uj, "axis", "xyz").split()])
        lower, upper = float(attr(uj, "limit", "lower")), float(attr(uj, "limit", "upper"))
        assert np.allclose(m.jnt_axis[i], axis)
        assert np.allclose(m.jnt_range[i], [lower, upper])
        assert np.allclose(m.jnt_range[i], [JOINT_MIN[i], JOINT_MAX[i]])
        assert float(attr(uj, "limit", "velocity")) == pytest.approx(JOINT_VELOCITY_LIMIT[i])
        # Joint frame origin in the world: MuJoCo's anchor vs the URDF's forward kinematics.
        child = attr(uj, "child", "link")
        T = u.get_transform(child, "base_footprint")
        assert np.allclose(d.xanchor[i], T[:3, 3], atol=1e-6)
        assert m.actuator_trntype[i] == mujoco.mjtTrn.mjTRN_JOINT
        assert m.actuator_trnid[i, 0] == i
        assert m.actuator_gainprm[i, 0] > 0  # a position servo


def test_urdf_and_mjcf_agree_on_masses(mj) -> None:
    mujoco, m, _ = mj
    root = ET.parse(urdf_path()).getroot()
    for link in root.findall("link"):
        name = link.get("name")
        if name == "base_footprint":
            continue
        mass = float(attr(link, "inertial/mass", "value"))
        bid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)
        assert bid > 0, name
        assert m.body_mass[bid] == pytest.approx(mass, rel=1e-5)
        # Principal inertias: positive and obeying the triangle inequality.
        a, b, c = sorted(m.body_inertia[bid])
        assert a > 0 and a + b >= c * (1 - 1e-6)


def test_dimensions_match_kuri_md(mj) -> None:
    mujoco, m, d = mj
    head = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "head_2_link")
    assert d.xpos[head][2] == pytest.approx(0.405, abs=1e-6)
    v, _ = model_gen.kuri_description().meshes["head.obj"]
    assert d.xpos[head][2] + v[:, 2].max() == pytest.approx(0.522, abs=0.003)
    # Body radius profile at the measured heights (mesh vertices on the lathe).
    bv, _ = model_gen.kuri_description().meshes["body.obj"]
    for z, r in meshes.BODY_PROFILE:
        assert float(meshes.body_radius(z)) == pytest.approx(r, abs=1e-9)
        ring = bv[np.abs(bv[:, 2] - z) < 0.004]
        if len(ring):
            radii = np.linalg.norm(ring[:, :2], axis=1)
            assert radii.max() == pytest.approx(r, abs=0.002)
    assert meshes.body_radius(np.linspace(0, 0.32, 200)).max() <= 0.154 + 1e-9


def test_screen_pose_and_link(mj) -> None:
    mujoco, m, d = mj
    pos, wxyz, size = screen_pose()
    assert size == (0.09, 0.09)
    assert pos[2] + 0.045 == pytest.approx(0.215, abs=0.002)
    assert pos[0] == pytest.approx(float(meshes.body_radius(pos[2])), abs=0.008)
    assert abs(pos[1]) < 1e-9
    # The screen frame's z axis points into the body, tilted back by 13 degrees.
    w, x, y, z = wxyz
    rot = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )
    outward = -rot[:, 2]
    assert np.degrees(np.arctan2(outward[2], outward[0])) == pytest.approx(13.0, abs=0.1)
    assert np.allclose(rot[:, 0], [0, 1, 0])  # image right = robot's left
    assert rot[2, 1] < -0.97 and rot[0, 1] > 0.2  # image down: down the panel, toward the front
    sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "screen")
    gid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "screen_panel")
    assert sid > 0 and gid >= 0
    assert np.allclose(d.xpos[sid], pos + [0, 0, 0.045], atol=1e-5)
    assert np.allclose(d.xquat[sid], wxyz, atol=1e-5) or np.allclose(d.xquat[sid], -wxyz, atol=1e-5)
    assert np.allclose(sorted(m.geom_size[gid][:2] * 2), [0.09, 0.09])


def _eyelid_covers_eye(q_lid: float) -> bool:
    """Does the eyelid cap, rotated by ``q_lid``, cross the centre ray of an eye opening?"""
    v, f = model_gen.kuri_description().meshes["eyelid.obj"]
    c, s = np.cos(q_lid), np.sin(q_lid)
    rot = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    v = v @ rot.T
    eye = meshes.eye_directions(model_gen.EYE_AZIMUTH)[0]
    # Angle of each triangle centre from the eye direction: covered when one is close.
    centres = v[f].mean(axis=1)
    u = centres / np.linalg.norm(centres, axis=1, keepdims=True)
    return bool((np.degrees(np.arccos(np.clip(u @ eye, -1, 1))) < 2.0).any())


def test_eye_openings_and_eyelid() -> None:
    v, _ = model_gen.kuri_description().meshes["head.obj"]
    u = v / np.linalg.norm(v, axis=1, keepdims=True)
    hole = np.arcsin(model_gen.EYE_DIAMETER / 2 / model_gen.HEAD_RADIUS)
    for eye in meshes.eye_directions(model_gen.EYE_AZIMUTH):
        ang = np.arccos(np.clip(u @ eye, -1, 1))
        assert ang.min() == pytest.approx(hole, abs=1e-3)  # a clean round rim, nothing inside
    assert not _eyelid_covers_eye(0.0)  # open
    assert _eyelid_covers_eye(0.41)  # closed
    assert not _eyelid_covers_eye(-0.16)  # happy


def test_viser_loads_the_urdf() -> None:
    import viser
    from viser.extras import ViserUrdf

    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        robot = ViserUrdf(server, urdf_path(), root_node_name="/kuri")
        assert list(robot.get_actuated_joint_names()) == list(JOINT_NAMES)
        robot.update_cfg(np.array([0.3, 0.1, 0.2]))
        lo, hi = np.array(robot.get_actuated_joint_limits()["head_1_joint"], dtype=float)
        assert (lo, hi) == pytest.approx((JOINT_MIN[0], JOINT_MAX[0]))
    finally:
        server.stop()


def test_yourdfpy_loads_meshes() -> None:
    import yourdfpy

    u = yourdfpy.URDF.load(str(urdf_path()))
    assert u.validate()
    names = {n for n in u.scene.geometry}
    assert any("head" in n for n in names) and any("screen" in n for n in names)
