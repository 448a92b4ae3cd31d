"""The world: scenes from the [world] table (URDF bodies, meshes, primitives), numpy forward
kinematics, exact collision and distance queries through python-fcl, pictures through
pybullet, and clear errors for bad inputs."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pyoppt.world import Scene, UnknownName, World, WorldFileError, WorldSpec, load_urdf, parse_urdf

ROOT = Path(__file__).resolve().parents[1]

ARM = """<?xml version="1.0"?>
<robot name="arm">
  <link name="base"/>
  <link name="upper"><collision><origin xyz="0 0 0.25"/>
    <geometry><cylinder radius="0.04" length="0.5"/></geometry></collision></link>
  <link name="tip"/>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="upper"/>
    <axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="tip_fixed" type="fixed"><parent link="upper"/><child link="tip"/>
    <origin xyz="0 0 0.5"/></joint>
</robot>
"""

#: A planar two-link arm on a lift: joint 1 about z at the base (0.1 m up), link 1 of 0.4 m
#: along its x, joint 2 about z, link 2 of 0.3 m, and a prismatic lift under it all.
TWO_LINK = """<robot name="two_link">
  <link name="world_base"/>
  <link name="carriage"/>
  <link name="link1"><collision><origin xyz="0.2 0 0" rpy="0 1.5707963267948966 0"/>
    <geometry><cylinder radius="0.02" length="0.4"/></geometry></collision></link>
  <link name="link2"><collision><origin xyz="0.15 0 0"/>
    <geometry><box size="0.3 0.04 0.04"/></geometry></collision></link>
  <link name="tool"/>
  <joint name="lift" type="prismatic"><parent link="world_base"/><child link="carriage"/>
    <axis xyz="0 0 1"/><limit lower="0" upper="0.5" effort="1" velocity="1"/></joint>
  <joint name="j1" type="revolute"><parent link="carriage"/><child link="link1"/>
    <origin xyz="0 0 0.1"/><axis xyz="0 0 1"/>
    <limit lower="-3.14" upper="3.14" effort="1" velocity="1"/></joint>
  <joint name="j2" type="continuous"><parent link="link1"/><child link="link2"/>
    <origin xyz="0.4 0 0"/><axis xyz="0 0 1"/></joint>
  <joint name="tool_joint" type="fixed"><parent link="link2"/><child link="tool"/>
    <origin xyz="0.3 0 0" rpy="0 0 1.5707963267948966"/></joint>
</robot>
"""


@pytest.fixture
def world(tmp_path):
    (tmp_path / "arm.urdf").write_text(ARM)
    spec = WorldSpec.model_validate(
        {
            "bodies": {
                "arm": {"urdf": "arm.urdf", "position": [0.6, 0, 1.0]},
                "table": {
                    "box": [0.4, 0.4, 0.37],
                    "position": [0.95, -0.2, 0.37],
                    "color": [0.6, 0.4, 0.2, 1],
                },
                "can": {
                    "cylinder": {"radius": 0.0375, "height": 0.23},
                    "position": [0.9, -0.1, 0.855],
                    "fixed": False,
                    "color": [1, 0, 0, 1],
                },
            }
        }
    )
    w = World(spec, base_dir=tmp_path)
    yield w
    w.close()


# Forward kinematics ---------------------------------------------------------------------------
def test_forward_kinematics_of_a_two_link_urdf_is_the_hand_computation(tmp_path):
    path = tmp_path / "two_link.urdf"
    path.write_text(TWO_LINK)
    model = load_urdf(path)
    assert model.joint_names == ("lift", "j1", "j2")
    assert model.limits["lift"] == (0.0, 0.5) and model.limits["j2"] == (-math.inf, math.inf)
    base = np.eye(4)
    base[:3, 3] = (1.0, 2.0, 0.5)
    for q1, q2, lift in [(0.0, 0.0, 0.0), (0.7, -1.9, 0.25), (-2.5, 3.0, 0.5)]:
        ts = model.link_transforms({"j1": q1, "j2": q2, "lift": lift}, base)
        x = 1.0 + 0.4 * math.cos(q1) + 0.3 * math.cos(q1 + q2)
        y = 2.0 + 0.4 * math.sin(q1) + 0.3 * math.sin(q1 + q2)
        z = 0.5 + lift + 0.1
        assert ts["tool"][:3, 3] == pytest.approx([x, y, z], abs=1e-12)
        assert ts["link2"][:3, 3] == pytest.approx(
            [1.0 + 0.4 * math.cos(q1), 2.0 + 0.4 * math.sin(q1), z], abs=1e-12
        )
        yaw = q1 + q2 + math.pi / 2  # the tool frame's fixed origin turns it a quarter more
        assert ts["tool"][:3, :3] == pytest.approx(
            np.array(
                [[math.cos(yaw), -math.sin(yaw), 0], [math.sin(yaw), math.cos(yaw), 0], [0, 0, 1]]
            ),
            abs=1e-12,
        )


def test_forward_kinematics_needs_no_pybullet_nor_fcl():
    code = "\n".join(
        [
            "import sys",
            "sys.modules.update(pybullet=None, fcl=None, trimesh=None)",
            "from pyoppt.world import Scene, parse_urdf",
            "s = Scene()",
            f"s.add('two', parse_urdf({TWO_LINK!r}))",
            "pos, rot = s.link_pose('two', 'tool', {'j1': 0.5})",
            "print(round(float(pos[0]), 6))",
        ]
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert float(r.stdout) == pytest.approx(0.4 * math.cos(0.5) + 0.3 * math.cos(0.5), abs=1e-6)


def test_world_forward_kinematics_of_named_links(world):
    pos, _ = world.link_pose("arm", "tip")
    assert pos == pytest.approx([0.6, 0, 1.5], abs=1e-12)
    world.set_joints("arm", ["shoulder"], [np.pi / 2])  # about +y: z turns into +x
    pos, rot = world.link_pose("arm", "tip")
    assert pos == pytest.approx([1.1, 0, 1.0], abs=1e-12)
    assert rot[:, 2] == pytest.approx([1, 0, 0], abs=1e-12)
    # a query at another configuration leaves the state alone
    pos, _ = world.link_pose("arm", "tip", joints={"shoulder": 0.0})
    assert pos == pytest.approx([0.6, 0, 1.5], abs=1e-12)
    assert world.scene.joint_values("arm") == {"shoulder": pytest.approx(np.pi / 2)}


# Collision and distance -----------------------------------------------------------------------
@pytest.fixture
def box_and_sphere():
    """A unit cube turned 45 degrees about z at (1, 0, 0): its edge points along +x to
    x = 1 + sqrt(1/2); a sphere of radius 0.1 beyond it on the x axis."""
    pytest.importorskip("fcl")
    s = Scene(
        {
            "bodies": {
                "box": {"box": [0.5, 0.5, 0.5], "position": [1, 0, 0], "rpy": [0, 0, math.pi / 4]},
                "ball": {"sphere": 0.1, "position": [2, 0, 0]},
            }
        }
    )
    return s, 1.0 + math.sqrt(0.5)


def test_box_and_sphere_apart_give_the_exact_distance_and_points(box_and_sphere):
    s, edge = box_and_sphere
    s.set_pose("ball", [edge + 0.3, 0, 0.2])  # over the edge's middle height, 0.3 out
    c = s.closest("box", "ball")
    assert c.distance == pytest.approx(0.2, abs=1e-9)
    assert c.point_a == pytest.approx([edge, 0, 0.2], abs=1e-6)
    assert c.point_b == pytest.approx([edge + 0.2, 0, 0.2], abs=1e-6)
    assert (c.body_a, c.link_a, c.body_b, c.link_b) == ("box", "box", "ball", "ball")
    assert not s.in_collision("box", "ball")
    assert s.in_collision("box", "ball", margin=0.25)
    # the other way round, the points follow the bodies
    c = s.closest("ball", "box")
    assert c.point_a == pytest.approx([edge + 0.2, 0, 0.2], abs=1e-6)
    # beyond a corner: the distance to the corner (edge, 0, 0.5)
    s.set_pose("ball", [edge + 0.3, 0, 0.9])
    assert s.distance("box", "ball") == pytest.approx(0.5 - 0.1, abs=1e-9)
    assert s.distance("box", "ball", max_distance=0.3) == 0.3
    assert s.closest("box", "ball", max_distance=0.3) is None


def test_box_and_sphere_overlapping_give_minus_the_depth(box_and_sphere):
    s, edge = box_and_sphere
    assert s.in_collision("box", "ball", poses={"ball": ([edge + 0.05, 0, 0], (0, 0, 0))})
    normal = np.array([math.sqrt(0.5), math.sqrt(0.5), 0.0])  # of the box's turned +x face
    s.set_pose("ball", np.array([1.0, 0, 0]) + (0.5 + 0.1 - 0.03) * normal)  # 3 cm into it
    assert s.in_collision("box", "ball")
    c = s.closest("box", "ball")
    assert c.distance == pytest.approx(-0.03, abs=1e-6)
    assert c.point_a == pytest.approx(np.array([1.0, 0, 0]) + 0.5 * normal, abs=1e-5)


def test_distances_and_collisions_in_a_world(world):
    # The can stands on the table: its base touches the top (z 0.74).
    assert world.distance("can", "table") == pytest.approx(0.0, abs=1e-9)
    world.set_pose("can", [0.9, -0.1, 0.955])
    assert world.distance("can", "table") == pytest.approx(0.1, abs=1e-9)
    assert not world.in_collision("can", "table")
    world.set_pose("can", [0.9, -0.1, 0.80])
    assert world.in_collision("can", "table")
    assert world.distance("can", "table") == pytest.approx(-0.055, abs=1e-6)
    # Swing the arm down onto the table.
    assert not world.in_collision("arm", "table", link_a="upper")
    world.set_joints("arm", ["shoulder"], [np.pi * 0.75])
    assert world.in_collision("arm", "table", link_a="upper")
    assert not world.in_collision("arm", "table", joints={"arm": {"shoulder": 0.0}})


def test_self_collision_skips_links_that_meet_at_a_joint():
    pytest.importorskip("fcl")
    s = Scene()
    s.add("two", parse_urdf(TWO_LINK))
    # link1 and link2 meet at j2 by construction: not a self-collision
    assert not s.in_collision("two", "two")
    # folded back, link2 (a box along its x) lies on link1 (a cylinder along its x)
    assert s.in_collision("two", "two", "link1", "link2", joints={"two": {"j2": math.pi}})
    # straight, they touch end to end at the joint (named pairs are not skipped)
    c = s.closest("two", "two", "link1", "link2")
    assert c.distance == pytest.approx(0.0, abs=1e-6)
    assert c.point_a[0] == pytest.approx(0.4, abs=1e-6)


# Meshes ---------------------------------------------------------------------------------------
@pytest.fixture
def mesh_files(tmp_path, monkeypatch):
    """An STL cube of 2 cm... in millimetres (20 mm), next to the problem, and an icosphere
    inside the package of an installed plugin ("meshpkg:meshes/ball.stl"): package data is
    looked for only in packages that provide pyoppt plugins."""
    trimesh = pytest.importorskip("trimesh")
    trimesh.creation.box(extents=(20.0, 20.0, 20.0)).export(tmp_path / "cube.stl")
    pkg = tmp_path / "site" / "meshpkg"
    (pkg / "meshes").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    info = tmp_path / "site" / "meshpkg-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: meshpkg\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[pyoppt]\nmeshpkg = meshpkg.plugin\n")
    trimesh.creation.icosphere(subdivisions=3, radius=0.05).export(pkg / "meshes" / "ball.stl")
    monkeypatch.syspath_prepend(str(tmp_path / "site"))
    return tmp_path


def test_a_trimesh_mesh_body_loads_and_collides(mesh_files):
    pytest.importorskip("fcl")
    s = Scene(
        {
            "bodies": {
                "cube": {"mesh": "cube.stl", "scale": 0.001, "position": [0, 0, 0.01]},
                "ball": {"mesh": "meshpkg:meshes/ball.stl", "position": [0.1, 0, 0.01]},
                "probe": {"sphere": 0.01, "position": [0, 0, 0.05]},
            }
        },
        base_dir=mesh_files,
    )
    (cube,) = s.shapes("cube")
    assert cube.geometry.kind == "mesh"
    # the cube's top face is at z = 0.02: the probe's bottom is 0.02 above it
    c = s.closest("cube", "probe")
    assert c.distance == pytest.approx(0.02, abs=1e-9)
    assert c.point_a[2] == pytest.approx(0.02, abs=1e-9)
    assert c.point_b == pytest.approx([0, 0, 0.04], abs=1e-6)
    c = s.closest("probe", "cube")  # points in the order asked
    assert c.point_a == pytest.approx([0, 0, 0.04], abs=1e-6)
    # mesh against mesh: the ball's faceted surface is within 1 mm of its radius
    assert s.distance("cube", "ball") == pytest.approx(0.1 - 0.01 - 0.05, abs=1e-3)
    assert not s.in_collision("cube", "ball")
    s.set_pose("ball", [0.05, 0, 0.01])
    assert s.in_collision("cube", "ball") and s.distance("cube", "ball") <= 0
    s.set_pose("probe", [0, 0, 0.025])
    assert s.in_collision("cube", "probe")


def test_a_urdf_link_with_a_mesh(mesh_files):
    pytest.importorskip("fcl")
    (mesh_files / "gripper.urdf").write_text(
        '<robot name="g"><link name="palm"><collision><origin xyz="0 0 0.5"/><geometry>'
        '<mesh filename="cube.stl" scale="0.001 0.001 0.002"/></geometry></collision></link>'
        "</robot>"
    )
    s = Scene(
        {
            "bodies": {
                "g": {"urdf": "gripper.urdf"},
                "ball": {"sphere": 0.01, "position": [0, 0, 0.55]},
            }
        },
        base_dir=mesh_files,
    )
    assert s.distance("g", "ball") == pytest.approx(0.55 - 0.5 - 0.02 - 0.01, abs=1e-9)


# Bad inputs -----------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "text, message",
    [
        ("this is not xml <", "not a URDF: it is not XML"),
        ("<html><body/></html>", "not a URDF: the root element is <html>, not <robot>"),
        ("<robot name='r'/>", "not a URDF: it has no <link>"),
        ("<robot><link name='a'/><link name='b'/></robot>", "links without a parent joint: a, b"),
        (
            "<robot><link name='a'/><joint name='j' type='revolute'><parent link='a'/>"
            "<child link='c'/></joint></robot>",
            "joint 'j': its child link 'c' is not a <link>",
        ),
        (
            "<robot><link name='a'><collision><geometry><box size='1 x 1'/></geometry></collision>"
            "</link></robot>",
            "link 'a' <collision> <box>: size='1 x 1' is not 3 numbers",
        ),
    ],
)
def test_a_urdf_that_is_not_a_urdf_names_the_body_and_file(tmp_path, text, message):
    (tmp_path / "bad.urdf").write_text(text)
    with pytest.raises(WorldFileError) as info:
        Scene({"bodies": {"robot": {"urdf": "bad.urdf"}}}, base_dir=tmp_path)
    err = info.value
    assert message in str(err)
    assert str(err).startswith(f"body 'robot' ({tmp_path / 'bad.urdf'}): ")
    assert err.body == "robot" and err.file == str(tmp_path / "bad.urdf")
    # the pyoppt command reports it as a mistake in the problem file
    assert "world.bodies.robot" in err.render()


def test_missing_files_name_the_body_and_file(tmp_path):
    with pytest.raises(
        WorldFileError,
        match=r"body 'cup' \(cup\.stl\): mesh 'cup\.stl' not "
        r"found at .*cup\.stl",
    ):
        Scene({"bodies": {"cup": {"mesh": "cup.stl"}}}, base_dir=tmp_path)
    with pytest.raises(
        WorldFileError,
        match=r"body 'arm' \(nope:arm\.urdf\): URDF 'nope:arm\.urdf': 'nope' is no package of an "
        r"installed pyoppt plugin",
    ):
        Scene({"bodies": {"arm": {"urdf": "nope:arm.urdf"}}}, base_dir=tmp_path)
    (tmp_path / "hand.urdf").write_text(
        '<robot><link name="palm"><visual><geometry><mesh filename="package://hand/palm.stl"/>'
        "</geometry></visual></link></robot>"
    )
    with pytest.raises(WorldFileError) as info:
        Scene({"bodies": {"hand": {"urdf": "hand.urdf"}}}, base_dir=tmp_path)
    assert str(info.value).startswith(
        f"body 'hand' ({tmp_path / 'hand.urdf'}): link 'palm' "
        "<visual>: mesh 'package://hand/palm.stl' not found"
    )


def test_a_file_trimesh_cannot_read_names_the_body_and_file(tmp_path):
    pytest.importorskip("trimesh")
    (tmp_path / "junk.stl").write_text("solid junk\nthis is no facet\n")
    with pytest.raises(
        WorldFileError,
        match=r"body 'junk' \(.*junk\.stl\): (trimesh cannot "
        r"read|the mesh file holds no triangles)",
    ):
        Scene({"bodies": {"junk": {"mesh": "junk.stl"}}}, base_dir=tmp_path)


def test_unknown_names_say_where_they_were_looked_for(world, tmp_path):
    with pytest.raises(KeyError, match='did you mean "table"'):
        world.body("tabel")
    with pytest.raises(UnknownName) as info:
        world.set_joints("arm", ["shouldr"], [0.1])
    assert str(info.value).startswith(
        f"no joint 'shouldr' in body 'arm' ({tmp_path / 'arm.urdf'}); did you mean \"shoulder\""
    )
    with pytest.raises(KeyError, match="no link 'tipp' in body 'arm'.*did you mean \"tip\""):
        world.link_pose("arm", "tipp")
    with pytest.raises(KeyError, match="no joint 'elbow' in body 'arm'"):
        world.distance("arm", "table", joints={"arm": {"elbow": 1.0}})
    with pytest.raises(KeyError, match="joint 'tip_fixed' in body 'arm' .* is fixed"):
        world.set_joints("arm", {"tip_fixed": 0.1})
    with pytest.raises(ValueError, match="link 'tip' of body 'arm' has no collision geometry"):
        world.distance("arm", "table", link_a="tip")


def test_body_needs_exactly_one_shape():
    with pytest.raises(ValueError, match="exactly one of urdf, box, cylinder, sphere or mesh"):
        WorldSpec.model_validate({"bodies": {"x": {"box": [1, 1, 1], "sphere": 1.0}}})
    with pytest.raises(ValueError, match="scale applies to a mesh body only"):
        WorldSpec.model_validate({"bodies": {"x": {"box": [1, 1, 1], "scale": 2.0}}})


# Extras ---------------------------------------------------------------------------------------
def test_the_spec_and_the_scene_import_no_extra():
    code = (
        "import sys\nimport pyoppt.world.spec\nimport pyoppt.world\n"
        "from pyoppt.world import Scene, World\n"
        "print(sorted(m for m in ('pybullet', 'trimesh', 'fcl') if m in sys.modules))"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "[]"


@pytest.mark.parametrize(
    "module, call",
    [
        ("fcl", lambda s, d: s.distance("a", "b")),
        ("trimesh", lambda s, d: s.add_mesh("m", d / "x.stl")),
        (
            "pybullet",
            lambda s, d: World(WorldSpec.model_validate({"bodies": {"a": {"sphere": 0.1}}})).render(
                width=8, height=8
            ),
        ),
    ],
)
def test_a_missing_extra_gives_one_line_naming_it(monkeypatch, tmp_path, module, call):
    (tmp_path / "x.stl").write_text("")
    s = Scene({"bodies": {"a": {"sphere": 0.1}, "b": {"sphere": 0.1, "position": [1, 0, 0]}}})
    monkeypatch.setitem(sys.modules, module, None)
    with pytest.raises(
        ModuleNotFoundError,
        match=r"needs (python-fcl|trimesh|pybullet): "
        r'pip install "pyoppt\[world\]"$',
    ) as info:
        call(s, tmp_path)
    assert info.value.name == module and "\n" not in str(info.value)


# Rendering, and the pybullet mirror -----------------------------------------------------------
def test_render_draws_the_scene(world):
    img = world.render(width=160, height=120, target=(0.9, -0.1, 0.8), distance=1.2)
    assert img.shape == (120, 160, 3) and img.dtype == np.uint8
    red = (img[..., 0] > 150) & (img[..., 1] < 60) & (img[..., 2] < 60)
    assert red.sum() > 20  # the red can is in view
    world.set_pose("can", [0.9, -3.0, 0.855])  # out of view
    img = world.render(width=160, height=120, target=(0.9, -0.1, 0.8), distance=1.2)
    assert ((img[..., 0] > 150) & (img[..., 1] < 60) & (img[..., 2] < 60)).sum() == 0


def test_render_draws_a_mesh_body(mesh_files):
    w = World(
        WorldSpec.model_validate(
            {"bodies": {"cube": {"mesh": "cube.stl", "scale": 0.01, "color": [0, 0, 1, 1]}}}
        ),
        mesh_files,
    )
    try:
        img = w.render(width=80, height=60, target=(0, 0, 0), distance=1.0)
        blue = (img[..., 2] > 150) & (img[..., 0] < 60) & (img[..., 1] < 60)
        assert blue.sum() > 50
    finally:
        w.close()


def test_the_world_reads_back_what_pybullet_code_did(world):
    """Playback saves and restores poses through pybullet itself; the queries follow."""
    pb, c = world.pb, world.client
    world.set_joints("arm", ["shoulder"], [0.3])
    assert pb.getJointState(world.body("arm"), world.joint("arm", "shoulder"), physicsClientId=c)[
        0
    ] == pytest.approx(0.3)
    pb.resetJointState(
        world.body("arm"), world.joint("arm", "shoulder"), np.pi / 2, physicsClientId=c
    )
    pb.resetBasePositionAndOrientation(
        world.body("can"), [0.9, -0.1, 0.955], [0, 0, 0, 1], physicsClientId=c
    )
    assert world.link_pose("arm", "tip")[0] == pytest.approx([1.1, 0, 1.0], abs=1e-9)
    assert world.distance("can", "table") == pytest.approx(0.1, abs=1e-9)


def test_shared_world_is_one_per_spec(tmp_path):
    spec = WorldSpec.model_validate({"bodies": {"b": {"sphere": 0.1}}})
    a, b = World.shared(spec), World.shared(spec)
    assert a is b
    a.close()
    assert World.shared(spec) is not a


def test_a_problem_file_with_a_mesh_object(mesh_files):
    pytest.importorskip("fcl")
    from pyoppt.contracts.registry import default_manager
    from pyoppt.problem.build import make_world
    from pyoppt.problem.config import load_problem

    problem = mesh_files / "rs_mesh.toml"
    problem.write_text(
        (ROOT / "problems" / "rocksample_7_8.toml").read_text()
        + '\n[world.bodies.cube]\nmesh = "cube.stl"\nscale = 0.001\n'
        "[world.bodies.ball]\nsphere = 0.01\nposition = [0, 0, 0.05]\n"
    )
    world = make_world(load_problem(problem, registry=default_manager().registry))
    try:
        assert world.distance("cube", "ball") == pytest.approx(0.03, abs=1e-9)
    finally:
        world.close()


def test_package_data_is_found_without_importing_and_only_in_plugin_packages(tmp_path):
    # `urdf = "this:x.urdf"` once imported the module `this` (and printed the Zen of Python):
    # naming a module in a problem file must run none of its code.
    import subprocess
    import sys

    code = (
        "import sys\n"
        "from pyoppt.world.files import resolve_file\n"
        "for ref in ('this:x.urdf', 'antigravity:x', 'os:x', 'pyoppt_movo:robot/nope.urdf'):\n"
        "    try:\n"
        "        resolve_file(ref, None, 'URDF')\n"
        "    except FileNotFoundError as exc:\n"
        "        print(exc)\n"
        "print(sorted(m for m in ('this', 'antigravity', 'pyoppt_movo') if m in sys.modules))\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    lines = r.stdout.splitlines()
    assert "'this' is no package of an installed pyoppt plugin" in lines[0]
    assert "'antigravity' is no package of an installed pyoppt plugin" in lines[1]
    assert "'os' is no package of an installed pyoppt plugin" in lines[2]
    assert "URDF 'pyoppt_movo:robot/nope.urdf' not found" in lines[3]
    assert lines[-1] == "[]"  # nothing was imported
    assert "Beautiful is better than ugly" not in r.stdout
