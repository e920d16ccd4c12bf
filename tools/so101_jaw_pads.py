#!/usr/bin/env python
"""SO-101 jaw pads, jaw-gap table, TCP/jaw-centre offset and named-state checks.

Run with the project venv:  .venv/bin/python tools/so101_jaw_pads.py [--srdf robots/so101/so101.srdf]

What it does (all numbers printed; robots/so101/NOTES.md quotes them):
  1. Loads the SO-101 URDF shipped in example-robot-data and the two jaw STL meshes
     (binary STL parsed with numpy, no trimesh needed) and prints, per 1 mm slice along the
     finger, the innermost x of each jaw (the inner faces are stepped: 7.9 / 9.9 / 11.6 mm
     from the jaw mid-plane at gripper=0).
  2. Defines PADS (boxes; module constant, imported by tools/so101_collision_pairs.py) and
     checks that each pad's inner face coincides with the real jaw's innermost (tip) face.
  3. Jaw gap = coal distance between the two pad boxes, with pinocchio FK of the gripper joint;
     compared with the distance between the same finger sections of the real meshes.
  4. Jaw centre (midpoint between the pad inner faces on the TCP's x line) in gripper_frame_link.
  5. Named states of the SRDF: TCP pose, limits, self-collision (meshes + pads, SRDF pairs
     removed), clearance to the table plane z=0.
  6. Top-down IK reachability (damped least squares, 6-D for a yaw sweep and 5-D with free yaw).
"""

from __future__ import annotations

import argparse
import os
import site
import struct
import sys

import numpy as np

# --------------------------------------------------------------------------------------------
# Pads: boxes in the frame of `link`; size = full extents [x y z] in m, rpy in rad.
#   gripper_link: jaws close along x (moving jaw on +x), fingers point along -z.
#   moving_jaw_so101_v1_link: at gripper=0, x_m = x_g, y_m = z_g, z_m = -y_g, origin at the
#   jaw pivot (0.0202, 0.0188, -0.0234) in gripper_link.
# Inner faces: fixed pad x = -0.0079 (gripper_link), moving pad x = -0.0123 (moving frame,
# = +0.0079 in gripper_link at gripper=0): the real tip step faces. They span the finger from
# the tip up to z_g = -0.086, i.e. the tip step (7.9 mm, z_g < -0.095) and the second step
# (9.9 mm, -0.095..-0.085), so the real inner face is never more than 2.0 mm behind a pad face.
# --------------------------------------------------------------------------------------------
PADS = {
    "fixed_jaw_pad": {
        "link": "gripper_link",
        "size": [0.005, 0.010, 0.0184],
        "xyz": [-0.0104, -0.0002, -0.0952],
        "rpy": [0.0, 0.0, 0.0],
    },
    "moving_jaw_pad": {
        "link": "moving_jaw_so101_v1_link",
        "size": [0.005, 0.0194, 0.010],
        "xyz": [-0.0098, -0.0723, 0.0189],
        "rpy": [0.0, 0.0, 0.0],
    },
}

URDF_REL = "example-robot-data/robots/so_arm_description/urdf/so101.urdf"
ARM_JOINTS = ["shoulder_pan", "shoulder_lift", "elbow_flex", "wrist_flex", "wrist_roll"]
GAP_REF = {-0.17: 0.002, 0.0: 0.016, 0.3: 0.035, 0.6: 0.054, 1.0: 0.084}  # FIELD_NOTES
TABLE_ANGLES = [-0.174, 0.0, 0.1, 0.2, 0.3, 0.45, 0.6, 0.8, 1.0, 1.25, 1.5, 1.745]


def share_dir() -> str:
    for sp in site.getsitepackages():
        d = os.path.join(sp, "cmeel.prefix", "share")
        if os.path.exists(os.path.join(d, URDF_REL)):
            return d
    raise FileNotFoundError("example-robot-data not found in site-packages")


def load_stl(path: str) -> np.ndarray:
    """Binary STL -> (n, 3, 3) float array of triangle vertices."""
    with open(path, "rb") as f:
        b = f.read()
    n = struct.unpack("<I", b[80:84])[0]
    rec = np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
    return np.frombuffer(b[84 : 84 + 50 * n], dtype=rec)["v"].astype(float)


def pad_placements(pin):
    """{name: (link, pin.SE3 link->pad, size)}"""
    out = {}
    for name, p in PADS.items():
        M = pin.SE3(pin.rpy.rpyToMatrix(*p["rpy"]), np.array(p["xyz"], float))
        out[name] = (p["link"], M, np.array(p["size"], float))
    return out


def add_pads(pin, coal, model, gmodel):
    """Add the pads as coal.Box geometry objects to a pinocchio GeometryModel; returns ids."""
    ids = []
    for name, (link, M, size) in pad_placements(pin).items():
        fid = model.getFrameId(link)
        fr = model.frames[fid]
        go = pin.GeometryObject(name, fr.parentJoint, fid, fr.placement * M, coal.Box(*size))
        ids.append(gmodel.addGeometryObject(go))
    return ids


def section(T, z0, xr, yr=(-0.005, 0.005)):
    """Points where the plane z = z0 cuts the triangles T (n, 3, 3), kept if x in xr and y in yr."""
    z = T[:, :, 2] - z0
    pts = []
    for a, b in ((0, 1), (1, 2), (2, 0)):
        m = (z[:, a] * z[:, b]) < 0
        t = z[m, a] / (z[m, a] - z[m, b])
        pts.append(T[m, a] + t[:, None] * (T[m, b] - T[m, a]))
    P = np.concatenate(pts)
    keep = (P[:, 0] > xr[0]) & (P[:, 0] < xr[1]) & (P[:, 1] >= yr[0]) & (P[:, 1] <= yr[1])
    return P[keep]


def rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--srdf", default=os.path.join(os.path.dirname(__file__), "..", "robots", "so101", "so101.srdf"))
    ap.add_argument("--seed", type=int, default=7)
    args = ap.parse_args()

    import coal
    import pinocchio as pin

    share = share_dir()
    urdf = os.path.join(share, URDF_REL)
    model = pin.buildModelFromUrdf(urdf)
    data = model.createData()
    gmodel = pin.buildGeomFromUrdf(model, urdf, pin.COLLISION, package_dirs=[share])
    fg = model.getFrameId("gripper_link")
    fm = model.getFrameId("moving_jaw_so101_v1_link")
    ftcp = model.getFrameId("gripper_frame_link")
    jg = model.joints[model.getJointId("gripper")].idx_q

    def q_with_gripper(a, q=None):
        q = np.zeros(model.nq) if q is None else np.array(q, float)
        q[jg] = a
        return q

    def g_M_m(a):
        pin.framesForwardKinematics(model, data, q_with_gripper(a))
        return data.oMf[fg].actInv(data.oMf[fm])

    pin.framesForwardKinematics(model, data, np.zeros(model.nq))
    g_M_tcp = data.oMf[fg].actInv(data.oMf[ftcp])

    # ---- 1. mesh analysis -------------------------------------------------------------------
    def tris(goname, frame_id, a=0.0):
        pin.framesForwardKinematics(model, data, q_with_gripper(a))
        go = gmodel.geometryObjects[gmodel.getGeometryId(goname)]
        T = load_stl(go.meshPath) * go.meshScale
        X = data.oMf[frame_id].actInv(data.oMi[go.parentJoint] * go.placement)
        return np.einsum("ij,ntj->nti", X.rotation, T) + X.translation

    TF = tris("gripper_link_1", fg)  # wrist_roll_follower: carries the fixed jaw
    TMg = tris("moving_jaw_so101_v1_link_0", fg)  # moving jaw in gripper_link at gripper=0
    TMm = tris("moving_jaw_so101_v1_link_0", fm)  # moving jaw in its own frame
    VF, VM = TF.reshape(-1, 3), TMg.reshape(-1, 3)
    print("== 1. jaw meshes in gripper_link at gripper=0 (x: closing axis, z: along fingers)")
    print(f"fixed-jaw tip z = {VF[VF[:, 0] < 0][:, 2].min():+.4f}, moving-jaw tip z = {VM[:, 2].min():+.4f}")
    print("  exact plane sections z = const of the finger (|x| < 20 mm), |y| <= 5 mm:")
    print("  z [m]     fixed: inner x   y-range            moving: inner x   y-range")
    for z0 in np.arange(-0.104, -0.0395, 0.002):
        sF = section(TF, z0, (-0.02, 0.0))
        sM = section(TMg, z0, (0.0, 0.02))
        f = f"{sF[:, 0].max():+.4f}  {sF[:, 1].min():+.4f}..{sF[:, 1].max():+.4f}" if len(sF) else " " * 24
        m = f"{sM[:, 0].min():+.4f}  {sM[:, 1].min():+.4f}..{sM[:, 1].max():+.4f}" if len(sM) else ""
        print(f"  {z0:+.3f}    {f}       {m}")
    print(
        "gripper_frame_link (TCP) in gripper_link:",
        np.round(g_M_tcp.translation, 5),
        "rpy",
        np.round(pin.rpy.matrixToRpy(g_M_tcp.rotation), 5),
    )

    # ---- 2. pads ------------------------------------------------------------------------------
    pads = pad_placements(pin)
    _pf_link, pf_M, pf_size = pads["fixed_jaw_pad"]
    _pm_link, pm_M, pm_size = pads["moving_jaw_pad"]
    g_M_pm0 = g_M_m(0.0) * pm_M
    print("\n== 2. pads")
    for name, (link, M, size) in pads.items():
        print(f"{name}: link {link} size {size.tolist()} xyz {M.translation.round(5).tolist()} rpy {PADS[name]['rpy']}")
    fx_in = pf_M.translation[0] + pf_size[0] / 2
    c = g_M_pm0.translation
    mx_in = c[0] - pm_size[0] / 2  # moving pad x extent is along x_g at gripper=0
    mesh_fx = VF[(VF[:, 2] < -0.096) & (VF[:, 0] < 0)][:, 0].max()
    mesh_mx = VM[VM[:, 2] < -0.096][:, 0].min()
    print(
        f"inner faces at gripper=0 in gripper_link: fixed x={fx_in:+.4f} (mesh {mesh_fx:+.4f}),"
        f" moving x={mx_in:+.4f} (mesh {mesh_mx:+.4f})"
    )
    zr_f = (pf_M.translation[2] - pf_size[2] / 2, pf_M.translation[2] + pf_size[2] / 2)
    zr_m = (c[2] - pm_size[1] / 2, c[2] + pm_size[1] / 2)
    print(f"pad z ranges in gripper_link: fixed {zr_f[0]:+.4f}..{zr_f[1]:+.4f}, moving {zr_m[0]:+.4f}..{zr_m[1]:+.4f}")
    # how far behind the pad face is the real inner face (plane sections within the pad's y span)?
    ys = (pf_M.translation[1] - pf_size[1] / 2, pf_M.translation[1] + pf_size[1] / 2)
    recF, recM = [], []
    for z in np.arange(zr_f[0] + 0.0005, zr_f[1], 0.0005):
        sF = section(TF, z, (-0.02, 0.0), ys)
        if len(sF):
            recF.append(fx_in - sF[:, 0].max())
    for z in np.arange(zr_m[0] + 0.0005, zr_m[1], 0.0005):
        sM = section(TMg, z, (0.0, 0.02), ys)
        if len(sM):
            recM.append(sM[:, 0].min() - mx_in)
    print(
        f"real inner face behind the pad face over the pad length (0.5 mm sections, pad y span): "
        f"fixed {min(recF) * 1e3:.1f}..{max(recF) * 1e3:.1f} mm, moving {min(recM) * 1e3:.1f}..{max(recM) * 1e3:.1f} mm"
    )
    boxf, boxm = coal.Box(*pf_size), coal.Box(*pm_size)

    def bvh(T):
        m = coal.BVHModelOBBRSS()
        m.beginModel(len(T), 3 * len(T))
        for t in T:
            m.addTriangle(t[0], t[1], t[2])
        m.endModel()
        return m

    # real finger sections covered by the pads (same z cut-off at gripper=0)
    zcut = max(zr_f[1], zr_m[1])
    cF = TF.mean(1)
    cM = TMg.mean(1)
    finF = bvh(TF[(cF[:, 2] < zcut) & (cF[:, 0] < -0.003)])
    finM = bvh(TMm[cM[:, 2] < zcut])
    tipM = bvh(TMm[cM[:, 2] < -0.095])
    allF = bvh(TF[(cF[:, 2] < -0.042) & (cF[:, 0] < -0.003)])

    def T3(M):
        return coal.Transform3s(M.rotation, M.translation)

    def pad_gap(a):
        res = coal.DistanceResult()
        d = coal.distance(boxf, T3(pf_M), boxm, T3(g_M_m(a) * pm_M), coal.DistanceRequest(), res)
        return d, res.getNearestPoint1().copy(), res.getNearestPoint2().copy()

    def mesh_gap(bf, bm, a):
        return coal.distance(bf, coal.Transform3s(), bm, T3(g_M_m(a)), coal.DistanceRequest(), coal.DistanceResult())

    print("\n== 3. jaw gap (coal distance) vs gripper angle")
    print(
        f"  angle[rad]  pads[mm]  FIELD_NOTES[mm]  real finger sections z<{zcut:.3f} [mm]"
        "  real moving tip (z<-0.095) to fixed finger [mm]"
    )
    for a, ref in GAP_REF.items():
        d = pad_gap(a)[0]
        print(
            f"  {a:+.3f}     {d * 1e3:6.1f}    {ref * 1e3:6.1f}          {mesh_gap(finF, finM, a) * 1e3:6.1f}"
            f"                           {mesh_gap(allF, tipM, a) * 1e3:6.1f}"
        )
    print("  gap table (pads):")
    print("  | gripper [rad] | jaw gap [m] |")
    table = []
    for a in TABLE_ANGLES:
        d = pad_gap(a)[0]
        table.append((a, d))
        print(f"  | {a:+.3f} | {d:.4f} |")
    ang = np.linspace(-0.174533, 1.745329, 400)
    gp = np.array([pad_gap(a)[0] for a in ang])
    print(
        f"  monotonic: {bool(np.all(np.diff(gp) > 0))}; pads touch (gap 0) at gripper = "
        f"{np.interp(0.0, gp, ang) if gp[0] <= 0 else 'never within limits'}"
    )
    # pad-pad penetration-free lower bound: find angle where gap would be 0 by extrapolation
    # ---- 4. jaw centre vs TCP ----------------------------------------------------------------
    print("\n== 4. jaw centre relative to gripper_frame_link (TCP)")
    tcp = g_M_tcp
    for a in [0.0, 0.2, 0.3, 0.45, 0.6]:
        gMpm = g_M_m(a) * pm_M
        # moving pad inner face plane: point and normal (-x of the pad box) in gripper_link
        n = gMpm.rotation @ np.array([-1.0, 0, 0])
        p0 = gMpm.act(np.array([-pm_size[0] / 2, 0, 0]))
        o = tcp.translation
        dx = tcp.rotation[:, 0]  # TCP x axis (= -x of gripper_link)
        s = np.dot(p0 - o, n) / np.dot(dx, n)  # intersection of TCP x line with the moving face
        hit = o + s * dx
        mid = 0.5 * (o + hit)  # TCP origin lies on the fixed pad's inner face
        d, p1, p2 = pad_gap(a)
        mid_near = 0.5 * (p1 + p2)
        print(
            f"  gripper {a:+.2f}: width at TCP height {abs(s) * 1e3:5.1f} mm, jaw centre in TCP frame "
            f"{np.round(tcp.actInv(mid), 4).tolist()}; nearest-point midpoint (gap {d * 1e3:.1f} mm) "
            f"{np.round(tcp.actInv(mid_near), 4).tolist()}"
        )
    print(
        f"  fixed pad inner face in TCP frame: x = {tcp.actInv(np.array([fx_in, 0, pf_M.translation[2]]))[0]:+.4f}"
        f" (TCP origin is on it); pad z span in TCP frame {-(zr_f[1] - tcp.translation[2]):+.4f}"
        f"..{-(zr_f[0] - tcp.translation[2]):+.4f}"
    )

    # ---- 5. named states ------------------------------------------------------------------------
    print(f"\n== 5. named states (SRDF {os.path.relpath(args.srdf)})")
    gm = pin.buildGeomFromUrdf(model, urdf, pin.COLLISION, package_dirs=[share])
    add_pads(pin, coal, model, gm)
    gm.addAllCollisionPairs()
    n_all = len(gm.collisionPairs)
    pin.removeCollisionPairs(model, gm, args.srdf)
    # removeCollisionPairs works on geometry names by link, so the pads are covered too
    print(f"  collision pairs: {n_all} -> {len(gm.collisionPairs)} after SRDF disable_collisions")
    gdat = gm.createData()
    states = parse_group_states(args.srdf)
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    arm_links = {"upper_arm_link", "lower_arm_link", "wrist_link", "gripper_link", "moving_jaw_so101_v1_link"}
    arm_geoms = [k for k, go in enumerate(gm.geometryObjects) if model.frames[go.parentFrame].name in arm_links]

    def check(q):
        """-> (self-collision, [colliding geometry pairs], min self distance, lowest arm point z, TCP SE3)"""
        pin.framesForwardKinematics(model, data, q)
        T = data.oMf[ftcp].copy()
        pin.updateGeometryPlacements(model, data, gm, gdat)
        hit = pin.computeCollisions(model, data, gm, gdat, q, False)
        hits = [
            (gm.geometryObjects[cp.first].name, gm.geometryObjects[cp.second].name)
            for k, cp in enumerate(gm.collisionPairs)
            if gdat.collisionResults[k].isCollision()
        ]
        pin.computeDistances(model, data, gm, gdat, q)
        dmin = min(r.min_distance for r in gdat.distanceResults)
        zmin = min(lowest_z(gm.geometryObjects[k], gdat.oMg[k]) for k in arm_geoms)
        return hit, hits, dmin, zmin, T

    arm_states, grip_states = {}, {}
    for (sname, group), joints in states.items():
        q = np.zeros(model.nq)
        for jn, v in joints.items():
            q[model.joints[model.getJointId(jn)].idx_q] = v
        (arm_states if group == "arm" else grip_states)[sname] = q
    print("  lowest arm point = lowest vertex of upper_arm .. moving jaw (meshes and pads); table plane z = 0")
    for sname, q in arm_states.items():
        margin = np.minimum(q - lo, hi - q)[:5]
        hit, hits, dmin, zmin, T = check(q)
        yaw = np.arctan2(-T.rotation[1, 0], -T.rotation[0, 0])
        print(f"  {sname}: q(arm) = {np.round(q[:5], 4).tolist()}  min margin to limits {margin.min():.3f} rad")
        print(
            f"     TCP p = {np.round(T.translation, 4).tolist()}, approach z = {np.round(T.rotation[:, 2], 3).tolist()}"
            f" ({np.degrees(np.arcsin(-T.rotation[2, 2])):.1f} deg below horizontal),"
            f" closing x = {np.round(T.rotation[:, 0], 3).tolist()}"
            f", yaw (as Rz(yaw) diag(-1,1,-1)) {np.degrees(yaw):+.1f} deg"
        )
        for gname, gq in [*list(grip_states.items()), ("gripper 0", None), ("gripper max 1.745", None)]:
            v = gq[jg] if gq is not None else (0.0 if gname == "gripper 0" else hi[jg])
            qq = q_with_gripper(v, q)
            hit, hits, dmin, zmin, _ = check(qq)
            print(
                f"     + {gname:18s} ({v:+.3f} rad, jaw gap {pad_gap(v)[0] * 1e3:5.1f} mm): self-collision "
                f"{'YES ' + str(hits) if hit else 'none'}, min self distance {dmin * 1e3:5.1f} mm,"
                f" lowest arm point z = {zmin * 1e3:5.1f} mm"
            )
    qs = dict(arm_states)

    # ---- 6. IK ----------------------------------------------------------------------------------
    print("\n== 6. top-down IK, R = Rz(yaw) @ diag(-1, 1, -1)")
    rng = np.random.default_rng(args.seed)
    R0 = np.diag([-1.0, 1.0, -1.0])
    seeds = [qs.get("ready", np.zeros(model.nq)), qs.get("home", np.zeros(model.nq))]
    seeds += [rng.uniform(lo, hi) for _ in range(30)]

    def ik(target, dof, q0, iters=300, tol=1e-5):
        q = q0.copy()
        q[jg] = 0.0
        for _ in range(iters):
            pin.framesForwardKinematics(model, data, q)
            M = data.oMf[ftcp]
            dM = M.actInv(target)
            e = pin.log6(dM).vector
            J = -pin.Jlog6(dM.inverse()) @ pin.computeFrameJacobian(model, data, q, ftcp, pin.LOCAL)
            rows = [0, 1, 2, 3, 4] if dof == 5 else [0, 1, 2, 3, 4, 5]
            e, J = e[rows], J[rows][:, :5]
            if np.linalg.norm(e) < tol:
                return q, True
            dq = -J.T @ np.linalg.solve(J @ J.T + 1e-4 * np.eye(len(rows)), e)
            dqf = np.zeros(model.nv)
            dqf[:5] = dq
            q = np.clip(pin.integrate(model, q, dqf), lo, hi)
        return q, False

    def solve(p, yaw, dof, grip=0.6):
        """IK from each seed; first collision-free, above-table solution (jaws at `grip`), else the first solution."""
        T = pin.SE3(rz(yaw) @ R0, np.array(p, float))
        first = None
        for s0 in seeds:
            q, ok = ik(T, dof, s0)
            if ok:
                q[jg] = grip
                hit, _, dmin, zmin, Tq = check(q)
                cand = (hit, zmin, q, Tq, dmin)
                if not hit and zmin > 0:
                    return cand
                first = first or cand
        return first

    print(
        f"  seeds: ready, home, then 30 uniform random (default_rng({args.seed})); tolerance 1e-5 on the"
        " LOCAL log6 error; 5-D drops the angular error about the TCP z (approach) axis"
    )
    for p in [(0.21, 0.0, 0.0125 + 0.05), (0.0, 0.20, 0.02 + 0.05)]:
        print(f"  target p = {p}")
        r5 = solve(p, 0.0, 5)
        if r5:
            hit, zmin, q, Tq, dmin = r5
            yaw = np.arctan2(-Tq.rotation[1, 0], -Tq.rotation[0, 0])
            print(
                f"    5-D (free yaw): q = {np.round(q[:5], 4).tolist()}, resulting yaw {np.degrees(yaw):+.1f} deg;"
                f" self-collision {hit}, lowest arm point {zmin * 1e3:.1f} mm (jaws 0.6 rad)"
            )
        else:
            print("    5-D: NOT solved")
        ok_yaws, bad = [], []
        for yd in range(-180, 180, 15):
            r = solve(p, np.radians(yd), 6)
            (ok_yaws if (r and not r[0] and r[1] > 0) else bad).append(yd)
        print(
            f"    6-D, yaw sweep in 15 deg steps: solved + collision-free + above table for {ok_yaws}; fails for {bad}"
        )
        nat = np.degrees(np.arctan2(p[1], p[0] - 0.0388))
        for yd in sorted({0, 90, -90, 180, round(nat)}):
            r = solve(p, np.radians(yd), 6)
            print(
                f"      yaw {yd:+4d} deg: "
                + (
                    f"q = {np.round(r[2][:5], 4).tolist()}, self-collision {r[0]}, lowest arm point {r[1] * 1e3:.1f} mm"
                    if r
                    else "not solved"
                )
            )
        print(
            f"      (direction of the target from the shoulder_pan axis at x = 0.0388: {nat:+.1f} deg;"
            " at that yaw wrist_roll stays near 0)"
        )

    print("\n  reach of strictly top-down poses on the x axis (6-D, yaw 0, jaws 0.6 rad, collision-free, above table)")
    xs = np.arange(0.06, 0.401, 0.01)
    print("    TCP z    x = 0.06 .. 0.40 m in 0.01 m steps (o ok, c collides or below table, . no IK solution)")
    for z in [0.0125, 0.02, 0.04, 0.0625, 0.075, 0.08, 0.085, 0.09, 0.10]:
        row = []
        for x in xs:
            res = solve((x, 0.0, z), 0.0, 6)
            row.append("o" if (res and not res[0] and res[1] > 0) else ("c" if res else "."))
        okx = [x for x, c in zip(xs, row, strict=False) if c == "o"]
        rng_txt = f"{min(okx):.2f}..{max(okx):.2f}" if okx else "none"
        print(f"    {z:.4f}   {''.join(row)}   ok x: {rng_txt}")
    return 0


def lowest_z(go, oMg):
    """Lowest world z of a geometry object (mesh vertices or box corners)."""
    import coal

    geom = go.geometry
    if isinstance(geom, coal.Box):
        h = geom.halfSide
        corners = np.array([[sx * h[0], sy * h[1], sz * h[2]] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        P = corners
    else:
        P = _verts(go)
    return float(((oMg.rotation @ P.T).T + oMg.translation)[:, 2].min())


_VCACHE: dict = {}


def _verts(go):
    if go.meshPath not in _VCACHE:
        _VCACHE[go.meshPath] = np.unique(load_stl(go.meshPath).reshape(-1, 3), axis=0)
    return _VCACHE[go.meshPath] * go.meshScale


def parse_group_states(srdf_path):
    import xml.etree.ElementTree as ET

    out = {}
    root = ET.parse(srdf_path).getroot()
    for gs in root.findall("group_state"):
        out[(gs.get("name"), gs.get("group"))] = {j.get("name"): float(j.get("value")) for j in gs.findall("joint")}
    return out


if __name__ == "__main__":
    sys.exit(main())
