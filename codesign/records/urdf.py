"""A serial arm from a URDF file plus a placement file (docs/data-files.md, "URDF arms").

The URDF gives the kinematics (joint origins and axes), the joint limits and the link
inertials (mass, centre of mass, full inertia tensor); the placement file (TOML) says which
URDF links form the serial chain (base_link .. tool_link), which link carries each joint's
actuator and its housing (position, cylinder axis, radius, length), the calibration
technology and ratio, the published reach, and optionally the rated torques and speeds
(default: the URDF <limit effort/velocity>) and the pose sampler's joints.

Arm identifiers: a placement file naming its URDF (`urdf = "..."`), or
"robot.urdf::placement.toml". A `urdf` value "pkg:<distribution>/<path>" is a file of an
installed Python distribution (for example the Franka Emika Panda of example-robot-data,
"pkg:example-robot-data/panda_description/urdf/panda.urdf").

The URDF is parsed by yourdfpy. Fixed joints inside the chain are folded into the next
revolute joint's origin, and links fixed to a chain link (up to the tool link) are merged
into it. Units: m, rad, kg, kg m^2, N m, rad/s.
"""
from __future__ import annotations

import io
import math
from pathlib import Path

import numpy as np

from codesign.errors import DataError, InputError
from codesign.infra.files import read_input
from codesign.records.arm_data import (AXES, ActuatorMount, ArmData, ArmSampling, ChainJoint, Cylinder, Link,
                                       parse_cylinder)
from codesign.records.fields import Fields, load_toml

SEPARATOR = "::"
STRUCTURES = ("subtract_actuators", "add_actuators")
# A joint axis within this angle (rad) of the base's z axis turns about the vertical; a tool
# point within this distance (m) of the last axis lies on it.
AXIS_TOLERANCE = 1e-9


def is_urdf_arm(path) -> bool:
    """True if `path` names a URDF arm: 'x.urdf::p.toml', a .urdf file, or a placement file."""
    s = str(path)
    if SEPARATOR in s or s.lower().endswith(".urdf"):
        return True
    p = Path(s)
    if p.suffix.lower() == ".toml" and p.is_file():
        try:
            doc = load_toml(p)
        except Exception:
            return False
        return "urdf" in doc and "joints" not in doc
    return False


def locate_distribution_file(dist: str, rel: str) -> Path:
    """The installed file of Python distribution `dist` whose path ends with `rel`."""
    from importlib import metadata      # lazy: importlib.metadata (~23 ms, the email parser), only for URDF arms
    try:
        files = metadata.distribution(dist).files or []
    except metadata.PackageNotFoundError:
        raise InputError(f"URDF pkg:{dist}/{rel}: the Python distribution {dist!r} is not installed "
                         f"(pip install {dist})") from None
    rel = rel.strip("/")
    for f in files:
        if str(f).replace("\\", "/").endswith("/" + rel):
            return Path(metadata.distribution(dist).locate_file(f)).resolve()
    raise InputError(f"URDF pkg:{dist}/{rel}: no such file in the installed distribution {dist!r}")


def resolve_urdf(value: str, base: Path) -> Path:
    """A placement file's `urdf` value -> a file path (relative to the placement file)."""
    if value.startswith("pkg:"):
        dist, _, rel = value[4:].partition("/")
        return locate_distribution_file(dist, rel)
    p = Path(value)
    return p if p.is_absolute() else (base.parent / p)


def _split_id(path) -> tuple:
    s = str(path)
    if SEPARATOR in s:
        urdf, placement = s.split(SEPARATOR, 1)
        return Path(urdf), Path(placement)
    if s.lower().endswith(".urdf"):
        raise InputError(f"arm {s}: a URDF arm needs a placement file (--placement placement.toml, or "
                         f"'robot.urdf{SEPARATOR}placement.toml')")
    return None, Path(s)


def arm_id(urdf, placement) -> str:
    """The arm identifier of a URDF with a placement file."""
    return f"{urdf}{SEPARATOR}{placement}"


def _parse(urdf_path: Path):
    """The URDF's robot (yourdfpy), after a strict XML parse (yourdfpy alone recovers a truncated
    file silently) and the checks of the link tree (_check_tree)."""

    import yourdfpy                    # here: it imports trimesh (~1 s)
    urdf_path = Path(urdf_path)
    if not urdf_path.exists():
        raise InputError(f"URDF {urdf_path}: no such file")
    data = read_input(urdf_path, "URDF file")          # size-limited, named errors
    _strict_xml(data, urdf_path)
    try:
        robot = yourdfpy.URDF.load(io.BytesIO(data), mesh_dir=str(urdf_path.parent), load_meshes=False,
                                   build_scene_graph=False, load_collision_meshes=False).robot
    except Exception as e:             # the parser's own message names the XML problem
        raise InputError(f"URDF {urdf_path}: cannot be parsed ({e})") from None
    _check_tree(robot, urdf_path)
    return robot


def _strict_xml(data: bytes, where):
    """Refuse XML that is not well-formed, naming the element open where it breaks off (fed line
    by line so that the open elements are known when libxml2 stops)."""
    # lazy: lxml, only for URDF files
    from lxml import etree
    parser, open_elements = etree.XMLPullParser(events=("start", "end")), []
    try:
        for line in data.splitlines(keepends=True):
            parser.feed(line)
            for event, el in parser.read_events():
                if event == "start":
                    open_elements.append(f"<{el.tag} name={el.get('name')!r}>" if el.get("name") else f"<{el.tag}>")
                else:
                    open_elements.pop()
        parser.close()
    except etree.XMLSyntaxError as e:
        inside = f" inside {' '.join(open_elements[-3:])}" if open_elements else ""
        raise InputError(f"URDF {where}: not well-formed XML{inside} ({e}); a truncated or damaged file?") from None


def _check_tree(robot, where):
    """Links and joints form a tree: every name once, every joint between links that exist, every
    link the child of at most one joint, no cycle (a cycle would make every walk to the base endless)."""
    for kind, items in (("link", robot.links), ("joint", robot.joints)):
        seen = set()
        for x in items:
            if x.name in seen:
                raise DataError(where, f"{kind} {x.name}", f"one <{kind}> of each name", "defined twice")
            seen.add(x.name)
    links = {l.name for l in robot.links}
    parent_of = {}
    for j in robot.joints:
        for end in ("parent", "child"):
            if getattr(j, end) not in links:
                raise DataError(where, f"joint {j.name}", f"a {end} link defined by a <link> element",
                                getattr(j, end))
        if j.child in parent_of:
            raise DataError(where, f"joint {j.name}", f"a child link that no other joint has as its child "
                            f"(link {j.child!r} is already the child of joint {parent_of[j.child].name!r})", j.child)
        parent_of[j.child] = j
    for start in links:
        path, link = [start], start
        while link in parent_of:
            link = parent_of[link].parent
            if link == start:
                names = [parent_of[x].name for x in path]
                raise DataError(where, f"joint {names[0]}", "joints that form a tree", "a cycle of joints " +
                                " -> ".join(names))
            if len(path) > len(links):
                break                  # a cycle above start: found when its own links are the start
            path.append(link)


def _inertial(link, where=None):
    """(mass kg, COM m, inertia about the COM in link axes kg m^2) of a URDF link (zeros if none),
    checked (_check_inertial) when `where` names the URDF."""
    if link.inertial is None or link.inertial.mass is None:
        return 0.0, np.zeros(3), np.zeros((3, 3))
    o = np.eye(4) if link.inertial.origin is None else np.asarray(link.inertial.origin, dtype=float)
    I = np.zeros((3, 3)) if link.inertial.inertia is None else np.asarray(link.inertial.inertia, dtype=float)
    m = float(link.inertial.mass)
    if where is not None:
        _check_inertial(link.name, m, I, where)
    R = o[:3, :3]
    return m, o[:3, 3].copy(), R @ I @ R.T


TRIANGLE_TOLERANCE = 1e-6      # relative: URDF exports round the moments


def _check_inertial(name, m, I, where):
    """A physically possible rigid body: mass finite and >= 0; with mass, an inertia tensor that is
    finite, symmetric, positive definite and whose principal moments obey the triangle inequality
    (each at most the sum of the other two: I_xx + I_yy >= I_zz for a real mass distribution)."""
    field = f"link {name}"
    if not (math.isfinite(m) and m >= 0):
        raise DataError(where, f"{field}.inertial.mass", "a finite mass >= 0 (kg)", m)
    if m == 0:
        return
    if not np.all(np.isfinite(I)):
        raise DataError(where, f"{field}.inertial.inertia", "finite moments (kg m^2)", I.tolist())
    if np.abs(I - I.T).max() > 1e-9 * max(np.abs(I).max(), 1e-300):
        raise DataError(where, f"{field}.inertial.inertia", "a symmetric tensor", I.tolist())
    e = np.linalg.eigvalsh((I + I.T) / 2)
    if not e[0] > 0:
        raise DataError(where, f"{field}.inertial.inertia", "a positive definite tensor (principal moments > 0 "
                        "kg m^2)", f"principal moments {', '.join(format(x, '.4g') for x in e)}")
    if e[2] > (e[0] + e[1]) * (1 + TRIANGLE_TOLERANCE):
        raise DataError(where, f"{field}.inertial.inertia", "principal moments obeying the triangle inequality "
                        "(the largest at most the sum of the other two)",
                        f"{e[2]:.4g} > {e[0]:.4g} + {e[1]:.4g}")


def _merge(bodies):
    """One rigid body (mass, COM, inertia about the COM) from bodies given in one frame."""
    m = sum(b[0] for b in bodies)
    if m <= 0:
        return 0.0, np.zeros(3), np.zeros((3, 3))
    c = sum(b[0] * b[1] for b in bodies) / m
    I = np.zeros((3, 3))
    for mb, cb, Ib in bodies:
        d = cb - c
        I += Ib + mb * (d @ d * np.eye(3) - np.outer(d, d))
    return m, c, I


def _chain(robot, base_link: str, tool_link: str, where):
    """Joints from base_link to tool_link (URDF joint objects, in order)."""
    by_child = {j.child: j for j in robot.joints}
    names = {l.name for l in robot.links}
    for key, name in (("base_link", base_link), ("tool_link", tool_link)):
        if name not in names:
            raise DataError(where, key, f"a link of the URDF ({', '.join(sorted(names))})", name)
    out, link = [], tool_link
    while link != base_link:
        if link not in by_child or len(out) > len(by_child):     # (cycles are refused by _check_tree)
            raise DataError(where, "tool_link", f"a link below base_link {base_link!r} in the URDF tree", tool_link)
        j = by_child[link]
        out.append(j)
        link = j.parent
    return out[::-1]


def _origin(j) -> np.ndarray:
    return np.eye(4) if j.origin is None else np.asarray(j.origin, dtype=float)


def _equivalent_cylinder(m, c, I) -> Cylinder:
    """A solid cylinder along the link's longest COM direction with the tensor's moments about
    that axis (used only for the reach-scaling law of the structure's inertia)."""
    k = int(np.argmax(np.abs(c))) if np.any(c != 0) else 2
    axis = AXES[k]
    I_ax = max(float(I[k, k]), 1e-12)
    r = math.sqrt(2 * I_ax / m)
    t = (k + 1) % 3
    L = math.sqrt(max(12 * float(I[t, t]) / m - 3 * r * r, r * r))
    return Cylinder(axis, r, L)


def load_urdf_arm(path) -> ArmData:
    """Read a URDF arm (identifier: a placement file, or 'robot.urdf::placement.toml')."""
    urdf_path, placement = _split_id(path)
    root = Fields(load_toml(placement, "placement file"), placement)
    if urdf_path is None:
        urdf_path = resolve_urdf(root.string("urdf"), placement)
    elif root.has("urdf"):
        root.raw("urdf")               # the command line's URDF wins
    robot = _parse(urdf_path)
    name = root.string("name", robot.name or urdf_path.stem)
    source = root.string("source", f"URDF {urdf_path.name}")
    reach = root.number("reach", positive=True)
    structure = root.string("structure", "subtract_actuators", choices=set(STRUCTURES))
    cal = root.sub("calibration")
    cal_tech, cal_ratio = cal.string("technology"), cal.number("ratio", positive=True)
    cal.reject_unknown()
    base_link, tool_link = root.string("base_link"), root.string("tool_link")
    chain = _chain(robot, base_link, tool_link, placement)
    links_by_name = {l.name: l for l in robot.links}

    # Revolute joints of the chain; fixed joints fold into the next origin (or the tool offset).
    joints_urdf, origins, acc = [], [], np.eye(4)
    for j in chain:
        if j.type == "fixed":
            acc = acc @ _origin(j)
            continue
        if j.type not in ("revolute", "continuous"):
            raise DataError(placement, "tool_link", "a chain of revolute, continuous or fixed joints",
                            f"joint {j.name!r} of type {j.type!r}")
        joints_urdf.append(j)
        origins.append(acc @ _origin(j))
        acc = np.eye(4)
    tool = tuple(float(x) for x in acc[:3, 3])        # tool link origin in the last joint's frame
    n = len(joints_urdf)
    if n < 1:
        raise DataError(placement, "tool_link", "a chain with at least one revolute joint", tool_link)
    chain_links = [j.child for j in joints_urdf]

    # Per chain link: its own inertial and those of links fixed to it (up to the tool link).
    frames_of = {}                                      # link name -> (chain index 0..n, T in that link's frame)
    frames_of[base_link] = (0, np.eye(4))
    idx = 0
    for j in chain:
        if j.type == "fixed":
            k, T = frames_of[j.parent]
            frames_of[j.child] = (k, T @ _origin(j))
        else:
            idx += 1
            frames_of[j.child] = (idx, np.eye(4))
    # links fixed to a chain link and off the chain (covers, flanges) are merged into it;
    # whatever hangs below the tool link (a gripper) is not part of the arm
    beyond_tool = _descendants(robot, tool_link)
    todo = [ln for ln in frames_of if frames_of[ln][0] >= 1]
    while todo:
        parent = todo.pop()
        for j in robot.joints:
            if j.type == "fixed" and j.parent == parent and j.child not in frames_of and j.child not in beyond_tool:
                k, T = frames_of[parent]
                frames_of[j.child] = (k, T @ _origin(j))
                todo.append(j.child)
    per_link = [[] for _ in range(n + 1)]
    for lname, (k, T) in frames_of.items():
        m, c, I = _inertial(links_by_name[lname], urdf_path)
        if m > 0:
            R = T[:3, :3]
            per_link[k].append((m, R @ c + T[:3, 3], R @ I @ R.T))

    act_tables = {}
    for af in root.table_list("actuators", n):
        jn = af.string("joint")
        act_tables[jn] = af
    names = [j.name for j in joints_urdf]
    for jn in act_tables:
        if jn not in names:
            raise DataError(placement, "actuators.joint", f"a revolute joint of the chain ({', '.join(names)})", jn)
    link_index = {base_link: 0, **{ln: i + 1 for i, ln in enumerate(chain_links)}}
    joints, acts = [], []
    for i, j in enumerate(joints_urdf):
        af = act_tables[j.name]
        lim = j.limit
        lo = -math.pi if lim is None or lim.lower is None or j.type == "continuous" else float(lim.lower)
        hi = math.pi if lim is None or lim.upper is None or j.type == "continuous" else float(lim.upper)
        effort = None if lim is None or not lim.effort else float(lim.effort)
        vel = None if lim is None or not lim.velocity else float(lim.velocity)
        tau = af.number("rated_torque", effort, positive=True)
        w = af.number("max_speed", vel, positive=True)
        if tau is None or w is None:
            raise DataError(placement, f"{af.prefix}.rated_torque/max_speed",
                            "values (the URDF gives no <limit effort/velocity> for this joint)")
        O = origins[i]
        axis = np.asarray(j.axis if j.axis is not None else (1.0, 0.0, 0.0), dtype=float)
        axis = axis / np.linalg.norm(axis)
        joints.append(ChainJoint(j.name, tuple(float(x) for x in O[:3, 3]),
                                 tuple(tuple(float(x) for x in row) for row in O[:3, :3]),
                                 tuple(float(x) for x in axis), tau, w, lo, hi))
        carrier = af.string("link")
        if carrier not in link_index:
            raise DataError(placement, f"{af.prefix}.link", f"the base link or a child link of a chain joint "
                            f"({', '.join(link_index)})", carrier)
        shape = parse_cylinder(af)
        acts.append(ActuatorMount(link_index[carrier], af.vector("position"), shape))
        af.reject_unknown()

    links = []
    for l in range(1, n + 1):
        m, c, I = _merge(per_link[l])
        if m <= 0:
            raise DataError(urdf_path, f"link {chain_links[l - 1]}", "an <inertial> with a positive mass", m)
        cyl = _equivalent_cylinder(m, c, I)
        com = tuple(float(x) for x in c)
        inertia = tuple(tuple(float(x) for x in row) for row in (I + I.T) / 2)
        if structure == "subtract_actuators":
            links.append(Link(m, com, cyl, None, None, inertia))
        else:
            links.append(Link(None, None, cyl, m, com, inertia))

    sampling = _sampling(root, joints, tool, placement, _turns_freely(links[-1], [a for a in acts if a.link == n],
                                                                         joints[-1].axis))
    torque_poses = None
    if root.has("torque_poses"):
        tp = root.raw("torque_poses")
        ok = isinstance(tp, list) and tp and all(isinstance(r, list) and len(r) == n and
                                                  all(isinstance(x, (int, float)) for x in r) for r in tp)
        if not ok:
            raise DataError(placement, "torque_poses", f"a list of poses of {n} joint angles (rad)", tp)
        torque_poses = tuple(tuple(float(x) for x in r) for r in tp)
    root.reject_unknown()
    ident = str(placement) if SEPARATOR not in str(path) else arm_id(urdf_path, placement)
    return ArmData(name, source, reach, tuple(joints), tuple(links), tuple(acts), None, cal_tech, cal_ratio,
                   ident, tool=tool, sampling=sampling, torque_poses=torque_poses,
                   files=(str(Path(urdf_path).resolve()), str(placement.resolve())),
                   structure_tensors=True)


def _descendants(robot, link) -> set:
    out, todo = set(), [link]
    while todo:
        x = todo.pop()
        for j in robot.joints:
            if j.parent == x and j.child not in out:
                out.add(j.child)
                todo.append(j.child)
    return out


def _turns_freely(link: Link, mounts, axis) -> bool:
    """True if turning the last link about its joint axis leaves its mass distribution unchanged:
    COM on the axis and inertia commuting with rotations about it (the link inertial and any
    housing it carries)."""
    a = np.asarray(axis, dtype=float)
    K = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    m = link.mass if link.mass is not None else link.structure_mass
    c = np.asarray(link.com if link.com is not None else link.structure_com)
    I = np.asarray(link.inertia)
    scale = max(np.abs(I).max(), 1e-12)
    ok = np.linalg.norm(np.cross(a, c)) * m < AXIS_TOLERANCE and np.abs(K @ I - I @ K).max() < AXIS_TOLERANCE * scale
    for mount in mounts:
        e = np.zeros(3)
        e[AXES.index(mount.shape.axis)] = 1.0
        ok = ok and np.linalg.norm(np.cross(a, mount.position)) < AXIS_TOLERANCE and abs(abs(e @ a) - 1) < AXIS_TOLERANCE
    return bool(ok)


def _sampling(root: Fields, joints, tool, where, last_turns_freely=True) -> ArmSampling:
    """Sampled joints and ranges from the URDF limits. Joint 1 is fixed when it turns about the
    base's vertical (the whole arm turns: Lambda_v rotates, its eigenvalues stay); the last joint
    when the tool point lies on its axis and the last link is symmetric about that axis (nothing
    then changes). The placement's [sampling] table can say otherwise."""
    n = len(joints)
    names = [j.name for j in joints]
    fixed = {}
    a1 = np.asarray(joints[0].rotation) @ np.asarray(joints[0].axis)
    if abs(abs(a1[2]) - 1.0) < AXIS_TOLERANCE:
        fixed[0] = 0.0
    t = np.asarray(tool)
    if np.linalg.norm(np.cross(np.asarray(joints[-1].axis), t)) < AXIS_TOLERANCE and n > 1 and last_turns_freely:
        fixed[n - 1] = 0.0
    ranges = {i: (j.lower, j.upper) for i, j in enumerate(joints)}
    if root.has("sampling"):
        sf = root.sub("sampling")
        if sf.has("fixed"):
            ff = sf.sub("fixed")
            fixed = {}
            for k in ff.table:
                if k not in names:
                    raise DataError(where, f"sampling.fixed.{k}", f"a chain joint ({', '.join(names)})", k)
                fixed[names.index(k)] = ff.number(k)
        if sf.has("ranges"):
            rf = sf.sub("ranges")
            for k in rf.table:
                if k not in names:
                    raise DataError(where, f"sampling.ranges.{k}", f"a chain joint ({', '.join(names)})", k)
                lo, hi = rf.vector(k, 2)
                if not lo < hi:
                    raise DataError(where, f"sampling.ranges.{k}", "lower < upper (rad)", [lo, hi])
                ranges[names.index(k)] = (lo, hi)
        sf.reject_unknown()
    sampled = [i for i in range(n) if i not in fixed]
    if not sampled:
        raise DataError(where, "sampling.fixed", "at least one sampled joint", "all joints fixed")
    rr = []
    for i in sampled:
        lo, hi = ranges[i]
        if hi - lo > 2 * math.pi:                   # a full turn covers every pose of a revolute joint
            mid = (lo + hi) / 2
            lo, hi = mid - math.pi, mid + math.pi
        rr.append((float(lo), float(hi)))
    fx = sorted(fixed)
    return ArmSampling(tuple(sampled), tuple(rr), tuple(fx), tuple(float(fixed[i]) for i in fx))


# Housing classes of the skeleton (m): the packaged UR arms' estimates by joint size.
HOUSINGS = ((50.0, 0.05, 0.1), (0.0, 0.0375, 0.08))     # (torque at least N m, radius, length)


def placement_skeleton(urdf_path, base_link: str, tool_link: str) -> str:
    """A placement file to edit (TOML text): one actuator per revolute joint of the chain, carried
    by the joint's parent chain link, centred on the joint origin, coaxial with its axis."""
    urdf_path = Path(urdf_path)
    robot = _parse(urdf_path)
    chain = _chain(robot, base_link, tool_link, "--base-link/--tool-link")
    lines = [f'# Placement skeleton for {urdf_path.name} (codesign urdf-placement): check every value.',
             f'name = "{robot.name or urdf_path.stem}"', f'urdf = "{urdf_path.resolve()}"',
             'reach = 1.0                        # m: SET the published reach',
             f'base_link = "{base_link}"', f'tool_link = "{tool_link}"', 'structure = "subtract_actuators"',
             '', '[calibration]', 'technology = "hd"', 'ratio = 100.0']
    carrier, acc = base_link, np.eye(4)
    for j in chain:
        if j.type == "fixed":
            acc = acc @ _origin(j)
            continue
        O = acc @ _origin(j)
        axis = O[:3, :3] @ np.asarray(j.axis if j.axis is not None else (1.0, 0.0, 0.0), dtype=float)
        k = int(np.argmax(np.abs(axis)))
        tau = None if j.limit is None or not j.limit.effort else float(j.limit.effort)
        r, L = next((r, L) for t, r, L in HOUSINGS if (tau or 0.0) >= t)
        note = "" if abs(abs(axis[k]) - 1) < 1e-9 else f"   # joint axis {np.round(axis, 4).tolist()} is not along a frame axis"
        lines += ['', '[[actuators]]', f'joint = "{j.name}"', f'link = "{carrier}"',
                  f'position = {[round(float(x), 9) for x in O[:3, 3]]}', f'axis = "{AXES[k]}"{note}',
                  f'radius = {r}', f'length = {L}']
        if tau is None:
            lines.append('rated_torque = 1.0                 # N m: SET (the URDF gives no effort limit)')
        if j.limit is None or not j.limit.velocity:
            lines.append('max_speed = 1.0                    # rad/s: SET (the URDF gives no velocity limit)')
        carrier, acc = j.child, np.eye(4)
    return "\n".join(lines) + "\n"


if __name__ == "__main__":         # python -m codesign.records.urdf DIST PATH: print an installed URDF's path
    import sys
    if len(sys.argv) != 3:
        sys.exit("usage: python -m codesign.records.urdf DISTRIBUTION PATH (e.g. example-robot-data "
                 "panda_description/urdf/panda.urdf)")
    print(locate_distribution_file(sys.argv[1], sys.argv[2]))
