"""Cross-check geoflat's mass matrix (CRBA) and inverse dynamics (RNEA) against Pinocchio on the shipped URDFs and on random
trees, at random configurations. Usage: python pinocchio_check.py GEOFLAT_BINARY WORKDIR; or python pinocchio_check.py
--floating JSON for models with a floating base (see check_floating)."""
import json, subprocess, sys, os
import numpy as np
import pinocchio as pin

rng = np.random.default_rng(1)

def check_floating(path):
    """geoflat's spatial free-flyer models (written by tests/pinocchio.rs: URDFs whose root link is
    the body, configurations, and geoflat's link poses, M and tau) against Pinocchio with a
    JointModelFreeFlyer root (same q = (x, y, z, qx, qy, qz, qw) and v = (linear, angular) in the
    body frame)."""
    robots = json.load(open(path))
    worst = {"pose": 0.0, "M": 0.0, "tau": 0.0, "integrate": 0.0, "difference": 0.0}
    for r in robots:
        model = pin.buildModelFromUrdf(r["urdf"], pin.JointModelFreeFlyer())
        data = model.createData()

        def to_pin(q):
            """geoflat's q (continuous joints as angles) as Pinocchio's (as (cos, sin))."""
            qp = pin.neutral(model)
            for j in r["joints"]:
                pj = model.joints[model.getJointId("root_joint" if j["kind"] == "floating" else j["name"])]
                if j["kind"] == "floating":
                    qp[pj.idx_q:pj.idx_q + 7] = q[j["idx_q"]:j["idx_q"] + 7]
                elif pj.nq == 2:  # continuous: (cos, sin)
                    qp[pj.idx_q], qp[pj.idx_q + 1] = np.cos(q[j["idx_q"]]), np.sin(q[j["idx_q"]])
                else:
                    qp[pj.idx_q] = q[j["idx_q"]]
            return qp

        for c in r["cases"]:
            q, v, a = (np.array(c[k]) for k in ("q", "v", "a"))
            qp, vp, ap = to_pin(q), np.zeros(model.nv), np.zeros(model.nv)
            perm = np.zeros(len(v), dtype=int)
            for j in r["joints"]:
                pj = model.joints[model.getJointId("root_joint" if j["kind"] == "floating" else j["name"])]
                for k in range(pj.nv):
                    perm[j["idx_v"] + k] = pj.idx_v + k
            vp[perm], ap[perm] = v, a
            if "integrate" in c:
                it = c["integrate"]
                dvp = np.zeros(model.nv)
                dvp[perm] = it["dv"]
                # q ⊕ dv: geoflat's against Pinocchio's, compared by their difference (quaternion sign free)
                mine, theirs = to_pin(np.array(it["q"])), pin.integrate(model, qp, dvp)
                worst["integrate"] = max(worst["integrate"], np.abs(pin.difference(model, theirs, mine)).max())
                d = pin.difference(model, qp, to_pin(np.array(it["q1"])))[perm]
                worst["difference"] = max(worst["difference"], np.abs(np.array(it["difference"]) - d).max())
            pin.framesForwardKinematics(model, data, qp)
            for name, pose in c["poses"].items():
                f = data.oMf[model.getFrameId(name, pin.BODY)]
                R = np.array(pose["R"]).reshape(3, 3)
                worst["pose"] = max(worst["pose"], np.abs(R - f.rotation).max(), np.abs(np.array(pose["p"]) - f.translation).max())
            M = pin.crba(model, data, qp)
            M = (np.triu(M) + np.triu(M, 1).T)[np.ix_(perm, perm)]
            worst["M"] = max(worst["M"], np.abs(np.array(c["M"]) - M).max() / np.abs(M).max())
            tau = pin.rnea(model, data, qp, vp, ap)[perm]
            worst["tau"] = max(worst["tau"], np.abs(np.array(c["tau"]) - tau).max() / max(np.abs(tau).max(), 1e-12))
    print(f"floating base: {len(robots)} robots, max difference poses {worst['pose']:.2e}, M {worst['M']:.2e} (relative), tau {worst['tau']:.2e} (relative), "
          f"integrate {worst['integrate']:.2e}, difference {worst['difference']:.2e}")
    bad = {k: w for k, w in worst.items() if w > 1e-10}
    if bad:
        raise SystemExit(f"floating base differs from Pinocchio: {bad}")
    print("ok")

if sys.argv[1] == "--floating":
    check_floating(sys.argv[2])
    sys.exit(0)

geoflat, work = sys.argv[1], sys.argv[2]

def random_tree(n):
    links = ['<link name="world"/>']
    joints = []
    for i in range(n):
        m = rng.uniform(0.1, 2.0)
        a = rng.uniform(0.01, 0.2, 3)
        ixx, iyy, izz = a[1] + a[2], a[0] + a[2], a[0] + a[1]  # physical principal moments
        links.append(f'<link name="l{i}"><inertial><origin xyz="{" ".join(map(str, rng.uniform(-.3, .3, 3)))}" rpy="{" ".join(map(str, rng.uniform(-1, 1, 3)))}"/>'
                     f'<mass value="{m}"/><inertia ixx="{ixx}" ixy="0" ixz="0" iyy="{iyy}" iyz="0" izz="{izz}"/></inertial></link>')
        parent = "world" if i == 0 else f"l{rng.integers(0, i)}"
        kind = rng.choice(["revolute", "prismatic", "continuous"])
        axis = rng.normal(size=3); axis /= np.linalg.norm(axis)
        lim = '<limit lower="-3" upper="3" effort="1" velocity="1"/>' if kind != "continuous" else ""
        joints.append(f'<joint name="j{i}" type="{kind}"><parent link="{parent}"/><child link="l{i}"/>'
                      f'<origin xyz="{" ".join(map(str, rng.uniform(-.5, .5, 3)))}" rpy="{" ".join(map(str, rng.uniform(-1, 1, 3)))}"/>'
                      f'<axis xyz="{" ".join(map(str, axis))}"/>{lim}</joint>')
    return '<robot name="random">' + "".join(links) + "".join(joints) + "</robot>"

def pinocchio_variant(path):
    """The same dynamics in the URDF that Pinocchio's (urdfdom's) parser wants, written independently
    of geoflat's reader: only links, joints and inertials kept; an undeclared `world` declared;
    limits added to revolute / prismatic joints without them; a planar / floating root joint
    replaced by geoflat's planar free-flyer chain (x, z prismatic, pitch about +y)."""
    import xml.etree.ElementTree as ET
    src = ET.parse(path).getroot()
    strip = lambda tag: tag.split('}')[-1]
    robot = ET.Element("robot", name=src.get("name"))
    links = [e for e in src if strip(e.tag) == "link"]
    joints = [e for e in src if strip(e.tag) == "joint"]
    names = {l.get("name") for l in links}
    if "world" not in names and any(strip(c.tag) == "parent" and c.get("link") == "world" for j in joints for c in j):
        ET.SubElement(robot, "link", name="world")
    for l in links:
        out = ET.SubElement(robot, "link", name=l.get("name"))
        for c in l:
            if strip(c.tag) == "inertial":
                inert = ET.SubElement(out, "inertial")
                for cc in c:
                    ET.SubElement(inert, strip(cc.tag), dict(cc.attrib))
    for j in joints:
        kids = {strip(c.tag): c for c in j}
        if j.get("type") in ("planar", "floating"):
            parent, child = kids["parent"].get("link"), kids["child"].get("link")
            chain = [("free_flyer_x", "prismatic", "1 0 0"), ("free_flyer_z", "prismatic", "0 0 1"), ("free_flyer_pitch", "continuous", "0 1 0")]
            prev = parent
            for k, (name, kind, axis) in enumerate(chain):
                nxt = child if k == 2 else f"free_flyer_link_{k}"
                if k < 2:
                    ET.SubElement(robot, "link", name=nxt)
                e = ET.SubElement(robot, "joint", name=name, type=kind)
                ET.SubElement(e, "parent", link=prev); ET.SubElement(e, "child", link=nxt)
                if k == 0 and "origin" in kids:
                    ET.SubElement(e, "origin", dict(kids["origin"].attrib))
                ET.SubElement(e, "axis", xyz=axis)
                if kind == "prismatic":
                    ET.SubElement(e, "limit", lower="-100", upper="100", effort="1", velocity="1")
                prev = nxt
            continue
        e = ET.SubElement(robot, "joint", name=j.get("name"), type=j.get("type"))
        for tag in ("parent", "child", "origin", "axis", "limit"):
            if tag in kids:
                ET.SubElement(e, tag, dict(kids[tag].attrib))
        if j.get("type") in ("revolute", "prismatic") and ("limit" not in kids or kids["limit"].get("lower") is None):
            e.remove(e.find("limit")) if e.find("limit") is not None else None
            ET.SubElement(e, "limit", lower="-100", upper="100", effort="1", velocity="1")
    out = os.path.join(work, "pin_" + os.path.basename(path))
    ET.ElementTree(robot).write(out)
    return out

def check(path, trials=10, pin_path=None):
    model = pin.buildModelFromUrdf(pin_path or path)
    data = model.createData()
    qs = [rng.uniform(-2, 2, 64) for _ in range(trials)]
    proc = subprocess.run([geoflat, "mass-matrix", path], input="\n".join(json.dumps({"q": []}) for _ in []), capture_output=True, text=True)
    names = json.loads(proc.stdout.splitlines()[0])["coordinates"]
    lines = []
    pin_ms = []
    pin_taus = []
    for q in qs:
        ours = q[:len(names)]
        qd = rng.uniform(-2, 2, len(names))
        qdd = rng.uniform(-2, 2, len(names))
        lines.append(json.dumps({"q": list(ours), "qd": list(qd), "qdd": list(qdd)}))
        qp = pin.neutral(model)
        for k, name in enumerate(names):
            j = model.joints[model.getJointId(name)]
            if j.nq == 2:  # continuous: (cos, sin)
                qp[j.idx_q], qp[j.idx_q + 1] = np.cos(ours[k]), np.sin(ours[k])
            else:
                qp[j.idx_q] = ours[k]
        M = pin.crba(model, data, qp)
        M = np.triu(M) + np.triu(M, 1).T
        perm = [model.joints[model.getJointId(n)].idx_v for n in names]
        pin_ms.append(M[np.ix_(perm, perm)])
        v = np.zeros(model.nv); a = np.zeros(model.nv)
        v[perm] = qd; a[perm] = qdd
        pin_taus.append(pin.rnea(model, data, qp, v, a)[perm])
    proc = subprocess.run([geoflat, "mass-matrix", path], input="\n".join(lines) + "\n", capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(f"geoflat mass-matrix failed on {path}: {proc.stderr}")
    rows = [json.loads(l) for l in proc.stdout.splitlines()[1:]]
    worst = worst_tau = 0.0
    for r, b, t in zip(rows, pin_ms, pin_taus):
        a = np.array(r["M"])
        worst = max(worst, np.abs(a - b).max() / np.abs(b).max())
        tau = np.array(r["tau"])
        worst_tau = max(worst_tau, np.abs(tau - t).max() / max(np.abs(t).max(), 1e-12))
    print(f"{os.path.basename(path)}: {len(names)} coordinates, max relative difference M {worst:.2e}, tau {worst_tau:.2e}")
    if worst > 1e-10:
        raise SystemExit(f"mass matrix differs from Pinocchio on {path}: {worst:.3e}")
    if worst_tau > 1e-10:
        raise SystemExit(f"inverse dynamics differs from Pinocchio on {path}: {worst_tau:.3e}")

root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
for f in ["planar_rocket.urdf", "cartpole.urdf"]:
    check(os.path.join(root, "robots", f))
# URDFs written as real robot descriptions are (Drake-style acrobot with joints off the plane,
# glider with an off-plane elevator COM on a planar root joint): geoflat reads the originals.
for f in ["acrobot_drake_style.urdf", "glider_offplane_com.urdf"]:
    p = os.path.join(root, "tests", "data", "urdf", f)
    check(p, pin_path=pinocchio_variant(p))
for t in range(5):
    p = os.path.join(work, f"random_{t}.urdf")
    open(p, "w").write(random_tree(int(rng.integers(3, 9))))
    check(p)
print("ok")
