#!/usr/bin/env python3
"""Compare rtarm's dynamics with Pinocchio's on a standard-DH arm file.

    python3 scripts/pinocchio/compare.py --arm config/arms/puma560.toml \
        --rtarm $CARGO_TARGET_DIR/release/rtarm [--states 200] [--seed 1] \
        [--emit puma560.model]

Builds the Pinocchio model from the TOML itself (not through rtarm), draws
seeded random states (q within the joint limits, q̇ in ±3 rad/s, q̈ in
±5 rad/s², the ranges of rtarm's tests), and compares per state

    τ  rnea(q, q̇, q̈)                        vs rtarm "tau"
    M  crba(q), symmetrised                   vs "mass_matrix"
    h  nonLinearEffects − generalizedGravity  vs "bias"
    h  nonLinearEffects with gravity 0        vs "bias" (row bias_g0)
    g  computeGeneralizedGravity(q)           vs "gravity"

Reflected rotor inertia G²·Jm goes into `model.armature`, which Pinocchio's
rnea and crba add (checked below). Errors: max |Δ| over all entries and
states; relative = max over states of max|Δ| / max|Pinocchio value|.
`--emit` writes the model in joint frames for bench.cpp (one line a joint).
"""

import argparse
import json
import math
import subprocess
import sys
import tomllib

import numpy as np
import pinocchio as pin

MAX_SPEED, MAX_ACCELERATION = 3.0, 5.0


def sin_cos_deg(deg):
    """sin, cos of an angle in degrees, exact at multiples of 90° (as rtarm)."""
    if deg % 90.0 == 0.0:
        k = int(deg // 90.0) % 4
        return [(0.0, 1.0), (1.0, 0.0), (0.0, -1.0), (-1.0, 0.0)][k]
    return math.sin(math.radians(deg)), math.cos(math.radians(deg))


def rot(axis, deg):
    s, c = sin_cos_deg(deg)
    r = {"x": [[1, 0, 0], [0, c, -s], [0, s, c]], "z": [[c, -s, 0], [s, c, 0], [0, 0, 1]]}[axis]
    return pin.SE3(np.array(r, dtype=float), np.zeros(3))


def trans(x, y, z):
    return pin.SE3(np.eye(3), np.array([x, y, z], dtype=float))


def build_model(arm):
    """Standard DH ⁱ⁻¹Tᵢ = Rz(θᵢ) Tz(dᵢ) Tx(aᵢ) Rx(αᵢ), link data in DH frame i."""
    if arm["arm"].get("convention") != "standard-dh":
        sys.exit("compare.py handles convention = \"standard-dh\" only")
    model = pin.Model()
    model.name = arm["arm"]["name"]
    model.gravity = pin.Motion(np.array(arm["arm"].get("gravity", [0, 0, -9.81]) + [0, 0, 0], dtype=float))
    parent, previous_after = 0, pin.SE3.Identity()
    armature, limits = [], []
    for i, j in enumerate(arm["joint"]):
        a, alpha, d, theta = (j.get(k, 0.0) for k in ("a", "alpha_deg", "d", "theta_deg"))
        if j["type"] == "revolute":
            before, after, joint = rot("z", theta), trans(a, 0, d) * rot("x", alpha), pin.JointModelRZ()
        else:  # prismatic: d is the offset added to q
            before, after, joint = rot("z", theta) * trans(0, 0, d), trans(a, 0, 0) * rot("x", alpha), pin.JointModelPZ()
        jid = model.addJoint(parent, joint, previous_after * before, j.get("name", f"joint{i + 1}"))
        link, inertia = j["link"], j["link"]["inertia"]
        xx, yy, zz, xy, xz, yz = (inertia.get(k, 0.0) for k in ("xx", "yy", "zz", "xy", "xz", "yz"))
        tensor = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]], dtype=float)
        # Inertia about the COM in DH frame i, re-expressed in joint frame i.
        model.appendBodyToJoint(jid, pin.Inertia(link["mass"], np.array(link["com"], dtype=float), tensor), after)
        act = j.get("actuator", {})
        armature.append(act.get("gear_ratio", 1.0) ** 2 * act.get("rotor_inertia", 0.0))
        limits.append(act.get("position", [-math.pi, math.pi]))
        parent, previous_after = jid, after
    model.armature = np.array(armature)
    return model, np.array(limits, dtype=float)


def pinocchio_terms(model, data, q, qd, qdd, weightless):
    tau = pin.rnea(model, data, q, qd, qdd).copy()
    m = pin.crba(model, data, q).copy()
    m = np.triu(m) + np.triu(m, 1).T  # crba computes the upper triangle
    g = pin.computeGeneralizedGravity(model, data, q).copy()
    h = pin.nonLinearEffects(model, data, q, qd).copy() - g
    # h again without the cancellation of nle − g: nle of the model without gravity.
    h0 = pin.nonLinearEffects(weightless, weightless.createData(), q, qd).copy()
    return {"tau": tau, "mass_matrix": m, "bias": h, "bias_g0": h0, "gravity": g}


def rtarm_terms(binary, arm_file, q, qd, qdd):
    vec = lambda v: ",".join(repr(float(x)) for x in v)
    out = subprocess.run(
        [binary, "dynamics", "--arm", arm_file, "--q", vec(q), "--qd", vec(qd), "--qdd", vec(qdd), "--json"],
        check=True, capture_output=True, text=True,
    ).stdout
    r = json.loads(out)
    return r["implementation"], {k: np.array(r[k]) for k in ("tau", "mass_matrix", "bias", "gravity")}


def emit(model, limits, path, check):
    """Joint-frame model for bench.cpp, plus one state and Pinocchio's τ, M there."""
    with open(path, "w") as f:
        f.write(f"# {model.name}: written by scripts/pinocchio/compare.py for bench.cpp\n")
        f.write("gravity " + " ".join(repr(float(x)) for x in model.gravity.linear) + "\n")
        for i in range(1, model.njoints):
            p, y = model.jointPlacements[i], model.inertias[i]
            kind = "R" if model.joints[i].shortname() == "JointModelRZ" else "P"
            nums = [*p.translation, *p.rotation.flatten(), y.mass, *y.lever, *y.inertia.flatten(),
                    model.armature[i - 1], *limits[i - 1]]
            f.write(f"joint {kind} " + " ".join(repr(float(x)) for x in nums) + "\n")
        for name, v in check.items():
            f.write(f"check_{name} " + " ".join(repr(float(x)) for x in np.ravel(v)) + "\n")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--arm", default="config/arms/puma560.toml")
    ap.add_argument("--rtarm", default="target/release/rtarm", help="the rtarm binary")
    ap.add_argument("--states", type=int, default=200)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--emit", help="write the joint-frame model for bench.cpp here")
    args = ap.parse_args()

    with open(args.arm, "rb") as f:
        model, limits = build_model(tomllib.load(f))
    data = model.createData()
    rng = np.random.default_rng(args.seed)
    n = model.nv

    # Pinocchio must add the armature itself in rnea and crba (else we would).
    q, qdd = rng.uniform(limits[:, 0], limits[:, 1]), rng.uniform(-1, 1, n)
    with_armature = pin.rnea(model, data, q, np.zeros(n), qdd).copy(), pin.crba(model, data, q).diagonal().copy()
    saved, model.armature = model.armature.copy(), np.zeros(n)
    without = pin.rnea(model, data, q, np.zeros(n), qdd).copy(), pin.crba(model, data, q).diagonal().copy()
    model.armature = saved
    assert np.allclose(with_armature[0] - without[0], saved * qdd, rtol=1e-12, atol=1e-15), "rnea ignores armature"
    assert np.allclose(with_armature[1] - without[1], saved, rtol=1e-12, atol=1e-15), "crba ignores armature"

    weightless = pin.Model(model)
    weightless.gravity = pin.Motion.Zero()
    worst = {k: [0.0, 0.0] for k in ("tau", "mass_matrix", "bias", "bias_g0", "gravity")}
    implementation = None
    for _ in range(args.states):
        q = rng.uniform(limits[:, 0], limits[:, 1])
        qd = rng.uniform(-MAX_SPEED, MAX_SPEED, n)
        qdd = rng.uniform(-MAX_ACCELERATION, MAX_ACCELERATION, n)
        ref = pinocchio_terms(model, data, q, qd, qdd, weightless)
        implementation, got = rtarm_terms(args.rtarm, args.arm, q, qd, qdd)
        for k in worst:
            err = np.max(np.abs(got[k.removesuffix("_g0")] - ref[k]))
            worst[k][0] = max(worst[k][0], err)
            worst[k][1] = max(worst[k][1], err / np.max(np.abs(ref[k])))

    print(f"{model.name}: Pinocchio {pin.__version__} vs rtarm ({implementation}), "
          f"{args.states} states, seed {args.seed}; armature G²Jm = {np.array2string(saved, precision=4)}")
    print(f"{'term':<12} {'max |Δ|':>10} {'max rel':>10}")
    for k, (abs_err, rel_err) in worst.items():
        print(f"{k:<12} {abs_err:10.2e} {rel_err:10.2e}")

    if args.emit:
        emit(model, limits, args.emit, {"q": q, "qd": qd, "qdd": qdd, "tau": ref["tau"], "M": ref["mass_matrix"]})
        print(f"wrote {args.emit}")
    return 0 if max(r for _, r in worst.values()) < 1e-10 else 1


if __name__ == "__main__":
    sys.exit(main())
