"""This runtime's law steps against its peers' on the same inputs, in the same run. Prints JSON.

Peers, re-implemented from their published math, operation for operation as they publish it (numpy on column
vectors, scipy for expm and Euler angles), not copied:
- EquiContact's geometric admittance step (EquiContact-Experiment, indy_utils/geometric_admittance_control.py,
  ``calculate_control`` after its sensor read): f_G = [R^T R_d Kp R_d^T (p - p_d); (KR R_d^T R - R^T R_d KR)^v],
  V_b(k+1) = V_b + dt inv(M) (-f_G - K_d V_b + F_e), then the pose command g expm(dt V_b(k+1)^) as mm + xyz Euler
  degrees (its robot takes poses; there is no Jacobian in its step).
- The paper code's GIC step (GIC_Learning_public, gic_env/pih_env.py, ``impedance_control``, the model's matrices in
  hand): gains from the action (10^(a+2.5), 10^(1.5 a+2), 10^(0.6 a+2)), K_d = 8 sqrt(blkdiag(Kp, KR)),
  tau = J_b^T (-f_G - K_d V_b) + G.
Ours: ``GeometricAdmittance.step`` (compiled fast path, and the numpy reference path) from the same g, g_d, J_b, wrench,
gains and twist state to qdot_d = J_b^-1 V_b(k+1) (inside joint limits); ``GeometricImpedance.torque`` from the same
state to tau. Both answers are checked against the peer's on every tick (V_b(k+1), f_G, tau to 1e-12; the pose
command of EquiContact's step against g exp(dt V_b(k+1)^) from this package's exp_se3).
Per step, not the whole tick: benchmarks/tick_full.py has that. Timings: perf_counter_ns around one call, gc off, p50
and p99 over --ticks inputs drawn near the LR Mate's home pose.
Run: .venv/bin/python benchmarks/peers.py [--ticks N]
"""

import argparse
import gc
import json
import platform
import time

import numpy as np

from gac_runtime.core import geometry as G
from gac_runtime.core import kernels as K
from gac_runtime.core.laws import make_law
from gac_runtime.core.mapping import PAPER_MAPPING
from gac_runtime.model.kinematics import Kinematics
from gac_runtime.robots import LRMATE200ID7L as robot

try:
    from scipy.linalg import expm
    from scipy.spatial.transform import Rotation
except ImportError:  # scipy is the bench extra's (pip install '.[bench]'); the peers use it, this runtime does not
    expm = None

DT = 0.008  # the hardware cycle of the admittance law
M = np.array([4.0, 4.0, 4.0, 1.0, 1.0, 1.0])


# --- EquiContact: the geometric admittance step as it publishes it ------------------------------------------------
def _vee3(S):
    return np.array([S[2, 1], S[0, 2], S[1, 0]])


def _hat6(V):
    v, w = V[:3], V[3:]
    return np.array([[0, -w[2], w[1], v[0]], [w[2], 0, -w[0], v[1]], [-w[1], w[0], 0, v[2]], [0, 0, 0, 0]])


def equicontact_admittance(pe, Re, Vb, Fe, pd, Rd, Kp, KR, Kd, M, dt):
    """EquiContact's admittance: V_b(k+1) = V_b + dt M^-1 (-f_G - K_d V_b + F_e); (V_b(k+1), f_G)."""
    fg = np.zeros((6,))
    fg[:3] = Re.T @ Rd @ Kp @ Rd.T @ (pe - pd)
    fg[3:] = _vee3(KR @ Rd.T @ Re - Re.T @ Rd @ KR)
    return Vb + dt * np.linalg.inv(M) @ (-fg - Kd @ Vb + Fe), fg


def equicontact_step(pe, Re, Vb, Fe, pd, Rd, Kp, KR, Kd, M, dt):
    """EquiContact's whole step: its admittance, then the pose command g exp(dt V_b(k+1)^) in mm and Euler degrees."""
    ge = np.eye(4)
    ge[:3, :3] = Re
    ge[:3, 3] = pe
    Vb_next, fg = equicontact_admittance(pe, Re, Vb, Fe, pd, Rd, Kp, KR, Kd, M, dt)
    g_cmd = ge @ expm(dt * _hat6(Vb_next))
    pose = np.zeros((6,))
    pose[:3] = g_cmd[:3, 3] * 1000
    pose[3:] = Rotation.from_matrix(g_cmd[:3, :3]).as_euler("xyz", degrees=True)
    return Vb_next, fg, g_cmd, pose


# --- the paper's code: GIC as its environment computes it --------------------------------------------------------
def _vee_paper(S):
    return np.array([-S[1, 2], S[0, 2], -S[0, 1]]).reshape((-1, 1))


def paper_gic_step(action, x, R, xd, Rd, eV, Jb, Gq):
    """The paper code's GIC: tau = J_b^T (-f_G - K_d V_b) + G, gains from the action (eq. control_law_mod)."""
    kt_xy = pow(10, 1.0 * action[0:2] + 2.5)
    kt_z = pow(10, 1.5 * action[2] + 2.0)
    ko = pow(10, 0.6 * action[3:6] + 2.0)
    Kp, KR = np.diag(np.hstack((kt_xy, kt_z))), np.diag(ko)
    fp = R.T @ Rd @ Kp @ Rd.T @ (x - xd).reshape((-1, 1))
    fR = _vee_paper(KR @ Rd.T @ R - R.T @ Rd @ KR)
    fg = np.vstack((fp, fR))
    Kd = np.sqrt(np.block([[Kp, np.zeros((3, 3))], [np.zeros((3, 3)), KR]])) * 8
    tau = Jb.T @ (-fg - Kd @ eV) + Gq
    return tau.reshape((-1,)), fg.reshape((-1,))


# --- the inputs -------------------------------------------------------------------------------------------------
def inputs(n: int, rng) -> list[dict]:
    kin = Kinematics(robot)
    g_d = kin.forward(robot.q_home) @ G.make_pose(p=[0.0, 0.0, -0.05])
    out = []
    for _ in range(n):
        q = np.array(robot.q_home) + rng.normal(scale=0.05, size=6)
        qdot = rng.normal(scale=0.05, size=6)
        kin.update(q)
        g, J_b = kin.pose().copy(), kin.jacobian_body().copy()
        a = rng.uniform(-1, 1, 6)
        k = PAPER_MAPPING.gains(a)
        out.append({"g": g, "g_d": g_d, "J_b": J_b, "T_e": rng.normal(size=6), "a": a, "k": k,
                    "d": PAPER_MAPPING.damping(k), "V": rng.normal(scale=0.01, size=6), "qdot": qdot,
                    "gravity": kin.gravity(q)})
    return out


def _rel(a, b) -> float:
    """max |a - b| / max(1, |b|): relative for large entries (forces, torques), absolute near zero."""
    return float((np.abs(np.asarray(a) - b) / np.maximum(1.0, np.abs(b))).max())


def _stats(ns: np.ndarray) -> dict:
    us = ns[100:] / 1e3  # the first 100 warm the caches
    return {"p50_us": round(float(np.percentile(us, 50)), 2), "p99_us": round(float(np.percentile(us, 99)), 2)}


def admittance(xs: list[dict]) -> dict:
    """Ours (fast and reference) against EquiContact's step, same state in, answers compared on every tick."""
    laws = {"ours_fast": make_law("gac", M, DT, np.array(robot.qdot_max), fast=True),
            "ours_reference": make_law("gac", M, DT, np.array(robot.qdot_max), fast=False)}
    K.compile_all()
    t = {name: np.empty(len(xs), dtype=np.int64) for name in (*laws, "equicontact", "equicontact_to_V")}
    worst = {"V": 0.0, "f_G": 0.0, "pose_command": 0.0}
    M_mat = np.diag(M)
    for i, x in enumerate(xs):
        g, g_d, J_b, T_e, k, d = x["g"], x["g_d"], x["J_b"], x["T_e"], x["k"], x["d"]
        results = {}
        for name, law in laws.items():
            law.V[:] = x["V"]  # the same twist state going in (EquiContact's V_b is the measured one)
            t0 = time.perf_counter_ns()
            out = law.step(g, g_d, J_b, T_e, k, d)
            t[name][i] = time.perf_counter_ns() - t0
            results[name] = out
        pe, Re, pd, Rd = g[:3, 3], g[:3, :3], g_d[:3, 3], g_d[:3, :3]
        Kp, KR, Kd, Vb = np.diag(k[:3]), np.diag(k[3:]), np.diag(d), x["V"].copy()
        t0 = time.perf_counter_ns()
        V_next, fg, g_cmd, _pose = equicontact_step(pe, Re, Vb, T_e, pd, Rd, Kp, KR, Kd, M_mat, DT)
        t["equicontact"][i] = time.perf_counter_ns() - t0
        # the same step stopped at V_b(k+1): what the admittance itself costs in its style, before its pose output
        t0 = time.perf_counter_ns()
        equicontact_admittance(pe, Re, Vb, T_e, pd, Rd, Kp, KR, Kd, M_mat, DT)
        t["equicontact_to_V"][i] = time.perf_counter_ns() - t0
        for name, out in results.items():
            if out.scale != 1.0:  # a joint limit scaled our command (and V); the peer has no limits: not comparable
                continue
            worst["V"] = max(worst["V"], _rel(out.V, V_next))
            worst["f_G"] = max(worst["f_G"], _rel(out.wrench, fg))
        worst["pose_command"] = max(worst["pose_command"], _rel(g @ G.exp_se3(DT * V_next), g_cmd))
    stats = {name: _stats(v) for name, v in t.items()}
    fast = stats["ours_fast"]["p50_us"]
    return {"what": "from (g, g_d, J_b, wrench, gains, V_b) to the command: ours qdot_d = J_b^-1 V_b(k+1) inside the "
                    "joint limits; EquiContact's the pose g exp(dt V_b(k+1)^) in mm and xyz Euler degrees",
            "steps": stats, "max_rel_difference": worst,
            "ratio_equicontact_over_ours_fast": round(stats["equicontact"]["p50_us"] / fast, 2),
            "ratio_equicontact_to_V_over_ours_fast": round(stats["equicontact_to_V"]["p50_us"] / fast, 2)}


def impedance(xs: list[dict]) -> dict:
    """Ours (GIC torque) against the paper code's GIC step."""
    law = make_law("gic", M, 0.002, np.array(robot.qdot_max))
    t = {name: np.empty(len(xs), dtype=np.int64) for name in ("ours", "paper_code")}
    worst = {"tau": 0.0, "f_G": 0.0}
    for i, x in enumerate(xs):
        g, g_d, J_b = x["g"], x["g_d"], x["J_b"]
        t0 = time.perf_counter_ns()
        k = PAPER_MAPPING.gains(x["a"])  # the gains from the action are in both steps
        out = law.torque(g, g_d, J_b, x["qdot"], k, PAPER_MAPPING.damping(k), x["gravity"])
        t["ours"][i] = time.perf_counter_ns() - t0
        eV = (J_b @ x["qdot"]).reshape((-1, 1))  # the paper's code reads V_b from its robot state
        Gq = x["gravity"].reshape((-1, 1))
        t0 = time.perf_counter_ns()
        tau, fg = paper_gic_step(x["a"], g[:3, 3], g[:3, :3], g_d[:3, 3], g_d[:3, :3], eV, J_b, Gq)
        t["paper_code"][i] = time.perf_counter_ns() - t0
        worst["tau"] = max(worst["tau"], _rel(out.tau, tau))
        worst["f_G"] = max(worst["f_G"], _rel(out.wrench, fg))
    stats = {name: _stats(v) for name, v in t.items()}
    return {"what": "from (action, g, g_d, J_b, V_b, G(q)) to tau; V_b = J_b qdot outside the paper code's step "
                    "(its robot state hands it over), inside ours",
            "steps": stats, "max_rel_difference": worst,
            "ratio_paper_code_over_ours": round(stats["paper_code"]["p50_us"] / stats["ours"]["p50_us"], 2)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=5000)
    args = ap.parse_args()
    if expm is None:
        raise SystemExit("benchmarks/peers.py: the peers' steps need scipy: pip install '.[bench]' (make bench does)")
    if args.ticks < 200:
        raise SystemExit(f"--ticks: expected at least 200 (the first 100 are warm-up), got {args.ticks}")
    xs = inputs(args.ticks, np.random.default_rng(0))
    gc.disable()
    try:
        result = {"benchmark": "peers", "ticks": args.ticks, "python": platform.python_version(),
                  "admittance": admittance(xs), "impedance": impedance(xs)}
    finally:
        gc.enable()
    worst = [*result["admittance"]["max_rel_difference"].values(), *result["impedance"]["max_rel_difference"].values()]
    result["agree_to_1e-12"] = bool(max(worst) < 1e-12)
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
