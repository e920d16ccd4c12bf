#!/usr/bin/env python
"""Compute the SO-101 self-collision matrix (SRDF <disable_collisions>), MoveIt-Setup-Assistant style.

Run with the project venv:
    .venv/bin/python tools/so101_collision_pairs.py                      # print the XML block
    .venv/bin/python tools/so101_collision_pairs.py --write-srdf robots/so101/so101.srdf
(--write-srdf replaces the text between the "BEGIN generated disable_collisions" and
"END generated disable_collisions" comments of that SRDF.)

Method (per pair of links that carry collision geometry; gripper_frame_link has none):
  1. Adjacent: the two links are joined by a joint (parent/child in the URDF tree).
  2. Default:  not adjacent, and in collision at the default state q = 0 (all joints zero;
               0 is inside every joint's limits), checked with the original meshes.
  3. Always:   not 1-2, and in collision (original meshes) in >= 95 % of the random samples.
  4. Never:    not 1-3, and in collision in NONE of the random samples, neither with the original
               meshes nor with their convex hulls (hull = geom.buildConvexHull(False, "Qt"),
               then geom.convex). A hull contains its mesh, so "no hull contact" is the stricter
               test; the script asserts that every mesh contact also showed up as a hull contact.
  Every other pair stays enabled (collision checking on).
  Samples: --samples (default 20000) configurations drawn uniformly within the joint limits of
  all six joints (gripper included) with numpy.random.default_rng(--seed, default 20261212).
  The primitive jaw pads of tools/so101_jaw_pads.py (PADS) are included as extra geometry of
  gripper_link / moving_jaw_so101_v1_link in both the mesh and the hull set (--no-pads to skip).
  Mesh checks are only run where the hulls touch (mesh contact implies hull contact), except at
  q = 0 where every pair is checked with meshes.
  It also records the smallest hull-hull distance seen per pair (clearance of "Never" pairs).
"""

from __future__ import annotations

import argparse
import os
import re
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from so101_jaw_pads import PADS, URDF_REL, share_dir

ALWAYS_FRACTION = 0.95


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--samples", type=int, default=20000)
    ap.add_argument("--seed", type=int, default=20261212)
    ap.add_argument("--no-pads", action="store_true")
    ap.add_argument("--write-srdf", metavar="SRDF")
    args = ap.parse_args()

    import coal
    import pinocchio as pin

    share = share_dir()
    urdf = os.path.join(share, URDF_REL)
    model = pin.buildModelFromUrdf(urdf)
    data = model.createData()
    gmodel = pin.buildGeomFromUrdf(model, urdf, pin.COLLISION, package_dirs=[share])

    # geometry list: (link, parent joint, placement in joint frame, mesh geometry, hull geometry)
    geoms = []
    for go in gmodel.geometryObjects:
        link = model.frames[go.parentFrame].name
        mesh = go.geometry
        mesh.buildConvexHull(False, "Qt")
        geoms.append((link, go.parentJoint, go.placement.copy(), mesh, mesh.convex, go.name))
    if not args.no_pads:
        for name, p in PADS.items():
            fid = model.getFrameId(p["link"])
            fr = model.frames[fid]
            M = fr.placement * pin.SE3(pin.rpy.rpyToMatrix(*p["rpy"]), np.array(p["xyz"], float))
            box = coal.Box(*p["size"])
            geoms.append((p["link"], fr.parentJoint, M, box, box, name))

    links = []
    for g in geoms:
        if g[0] not in links:
            links.append(g[0])
    # adjacency: parent link of each link's joint
    body_of_joint = {}
    for f in model.frames:
        if f.type == pin.FrameType.BODY:
            body_of_joint.setdefault(f.parentJoint, f.name)
    adjacent = set()
    for f in model.frames:
        if f.type != pin.FrameType.BODY or f.name not in links:
            continue
        j = f.parentJoint
        if body_of_joint.get(j) == f.name and j > 0:
            parent_link = body_of_joint[model.parents[j]]
        else:  # attached by a fixed joint: the parent is the body that owns the joint
            parent_link = body_of_joint.get(j)
        if parent_link and parent_link != f.name and parent_link in links:
            adjacent.add(tuple(sorted((parent_link, f.name), key=links.index)))

    link_pairs = [(a, b) for i, a in enumerate(links) for b in links[i + 1 :]]
    gidx = {lk: [k for k, g in enumerate(geoms) if g[0] == lk] for lk in links}
    req_c = coal.CollisionRequest()
    req_d = coal.DistanceRequest()

    def placements(q):
        pin.forwardKinematics(model, data, q)
        return [data.oMi[g[1]] * g[2] for g in geoms]

    def T3(M):
        return coal.Transform3s(M.rotation, M.translation)

    def collide(ga, Ta, gb, Tb):
        res = coal.CollisionResult()
        return coal.collide(ga, Ta, gb, Tb, req_c, res) > 0

    def check_pair(a, b, Ts, use_mesh_always=False):
        """-> (hull_hit, mesh_hit, min hull distance)"""
        hull_hit = mesh_hit = False
        dmin = np.inf
        for i in gidx[a]:
            for j in gidx[b]:
                d = coal.distance(geoms[i][4], Ts[i], geoms[j][4], Ts[j], req_d, coal.DistanceResult())
                dmin = min(dmin, d)
                if d <= 0.0 or collide(geoms[i][4], Ts[i], geoms[j][4], Ts[j]):
                    hull_hit = True
                    if not mesh_hit and collide(geoms[i][3], Ts[i], geoms[j][3], Ts[j]):
                        mesh_hit = True
                elif use_mesh_always and not mesh_hit and collide(geoms[i][3], Ts[i], geoms[j][3], Ts[j]):
                    mesh_hit = True
        return hull_hit, mesh_hit, dmin

    lo, hi = model.lowerPositionLimit.copy(), model.upperPositionLimit.copy()
    q0 = np.zeros(model.nq)
    assert np.all(lo <= q0) and np.all(q0 <= hi)
    Ts0 = [T3(M) for M in placements(q0)]
    default = {}
    for p in link_pairs:
        if p in adjacent:
            continue
        default[p] = check_pair(*p, Ts0, use_mesh_always=True)[1]

    sampled = [p for p in link_pairs if p not in adjacent and not default[p]]
    hull_n = {p: 0 for p in sampled}
    mesh_n = {p: 0 for p in sampled}
    dmin = {p: np.inf for p in sampled}
    rng = np.random.default_rng(args.seed)
    t0 = time.time()
    for s in range(args.samples):
        q = rng.uniform(lo, hi)
        Ts = [T3(M) for M in placements(q)]
        for p in sampled:
            h, m, d = check_pair(*p, Ts)
            hull_n[p] += h
            mesh_n[p] += m
            dmin[p] = min(dmin[p], d)
            assert h or not m, f"mesh contact without hull contact for {p} at q={q}"
        if (s + 1) % 2000 == 0:
            print(f"  {s + 1}/{args.samples} samples, {time.time() - t0:.0f} s", file=sys.stderr)

    rows = []
    for p in link_pairs:
        if p in adjacent:
            rows.append((p, "Adjacent", ""))
        elif default[p]:
            rows.append((p, "Default", "in collision at q=0"))
        elif mesh_n[p] >= ALWAYS_FRACTION * args.samples:
            rows.append((p, "Always", f"mesh {mesh_n[p]}/{args.samples}"))
        elif hull_n[p] == 0:
            rows.append((p, "Never", f"min hull clearance {dmin[p] * 1e3:.1f} mm"))
        else:
            rows.append((p, None, f"mesh {mesh_n[p]}, hull {hull_n[p]} of {args.samples}; min {dmin[p] * 1e3:.1f} mm"))

    print(
        f"# {len(links)} links with geometry, {len(link_pairs)} link pairs, {args.samples} samples, seed {args.seed},"
        f" pads {'included' if not args.no_pads else 'excluded'}, {time.time() - t0:.0f} s"
    )
    for p, reason, info in rows:
        print(f"{p[0]:26s} {p[1]:26s} {reason or 'ENABLED':9s} {info}")

    pads_txt = " plus the jaw pads" if not args.no_pads else ""
    header = (
        f"    <!-- Generated by tools/so101_collision_pairs.py: {args.samples} uniform random configurations\n"
        f"         within the joint limits (all 6 joints), numpy.random.default_rng({args.seed}); pinocchio FK +\n"
        f"         coal collision of the URDF collision meshes AND their convex hulls{pads_txt}.\n"
        "         Never = no contact in any sample with meshes or hulls; Default = mesh contact at q=0;\n"
        "         Always = mesh contact in >= 95 % of samples. -->\n"
    )
    body = "".join(
        f'    <disable_collisions link1="{p[0]}" link2="{p[1]}" reason="{reason}"/>\n'
        for p, reason, _ in rows
        if reason
    )
    enabled = "".join(f"    <!-- checked: {p[0]} / {p[1]} ({info}) -->\n" for p, reason, info in rows if not reason)
    block = header + body + enabled
    if args.write_srdf:
        with open(args.write_srdf) as f:
            txt = f.read()
        pat = re.compile(
            r"(<!-- BEGIN generated disable_collisions -->\n).*?([ \t]*<!-- END generated disable_collisions -->)", re.S
        )
        if not pat.search(txt):
            raise SystemExit("markers not found in " + args.write_srdf)
        txt = pat.sub(lambda m: m.group(1) + block + m.group(2), txt)
        with open(args.write_srdf, "w") as f:
            f.write(txt)
        print("updated", args.write_srdf)
    else:
        print(block)
    return 0


if __name__ == "__main__":
    sys.exit(main())
