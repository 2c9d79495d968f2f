#!/usr/bin/env python3
"""The model's equations again, in numpy, as a reference for gustrig's RK4 step: its cost per
step and its trajectory, against the Rust build's, from one `gustrig bench model` run.

    gustrig bench model --seconds 10 --reference-data ref.json
    python3 tools/model_numpy_reference.py ref.json [--json]

The file holds what the right-hand side reads (modal matrices, mode values at the strips, the
structural coupling terms, the ONERA and polar coefficients, flow and harmonic gust), a start
state, the state REFERENCE_STEPS steps later as the Rust build integrated it, and the Rust
build's ns per step measured in the same run. This script integrates the same steps with its
own implementation of the equations (strip kinematics, ONERA attached flow with the
circulation lag, lift tilt, the polar's stall deficits and the second-order stall states, the
tip body's Munk moment, the quadratic structural coupling, the mass inverse) and fixed-step
RK4, then reports:

- the largest difference of the end states, relative to each block's largest value
  (displacements, velocities, aerodynamic states); it exits 1 above 1e-9, so CI holds the
  two implementations to each other;
- numpy's ns per step (best of three passes) and the ratio to the Rust build's.

Written as a researcher would write it: vectorised over the strips, no compiled extension.
"""
import argparse
import json
import math
import sys
import time

import numpy as np

AERO_STATES = 7
MIN_AIRSPEED_MPS = 0.1
TOLERANCE = 1e-9


class Rhs:
    def __init__(self, d):
        self.n, self.nv, self.nw, self.na = d["n"], d["nv"], d["nw"], d["na"]
        n, na = self.n, self.na
        self.S = np.array(d["strip_cols"]).reshape(n, na)
        self.tip_f = np.array(d["tip_f"])
        self.gust_w = np.array(d["gust_w"])
        self.gust_tip = d["gust_tip"]
        self.minv = np.array(d["minv"]).reshape(n, n)
        self.kc = np.array(d["kc"]).reshape(n, 2 * n)
        self.coupling = [(int(a), int(b), int(k), float(t)) for a, b, k, t in d["coupling"]]
        self.span, self.chord, self.b = d["span_m"], d["chord_m"], d["semichord_m"]
        self.rho, self.weight = d["rho_kg_per_m3"], d["strip_weight"]
        self.u, self.theta0 = d["airspeed_mps"], d["theta0_rad"]
        self.aero_active = d["aero_on"] and self.u > MIN_AIRSPEED_MPS
        self.munk_volume = d["munk_volume_m3"]
        a = d["aero"]
        self.o, self.polar = a["onera"], a["polar"]
        self.lift_tilt = a["lift_tilt"]
        self.lag_gain = 1.0 if a["lag_velocity_in_airspeed"] else 0.0
        self.gust = d["gust"]
        self.delay = d["convection_delay_s"]

    def gust_at(self, t):
        g = self.gust
        if g is None:
            return 0.0, 0.0
        t = t - self.delay
        w = 2.0 * math.pi * g["frequency_hz"]
        p2 = 2.0 * w * t + g["phase2_rad"]
        angle = g["a1_rad"] * math.sin(w * t) + g["a2_rad"] * math.sin(p2)
        rate = g["a1_rad"] * w * math.cos(w * t) + g["a2_rad"] * 2.0 * w * math.cos(p2)
        return angle, rate

    def deficits(self, alpha):
        p, a0 = self.polar, self.o["lift_slope_per_rad"]
        x = np.abs(alpha) - p["stall_angle_rad"]
        past = x > 0.0
        x = np.where(past, x, 0.0)
        s, d = np.sign(alpha), p["stall_width_rad"]
        bend = a0 * x * x / (x + d)
        drop = p["lift_drop"] * (1.0 - np.exp(-(x * x) / (d * d)))
        lift = np.where(past, s * (bend + drop), 0.0)
        moment = np.where(past, s * p["cm_stall_growth_per_rad2"] * x * x, 0.0)
        drag = np.where(past, -p["cd_stall_growth_per_rad2"] * x * x, 0.0)
        return lift, moment, drag

    def __call__(self, t, x):
        n, nv, nw, na = self.n, self.nv, self.nw, self.na
        f0, f1 = nv, nv + nw
        q, qd = x[:n], x[n : 2 * n]
        aero = x[2 * n :].reshape(AERO_STATES, na)
        dx = np.zeros_like(x)
        dx[:n] = qd
        force = np.zeros(n)
        S, b, o, u = self.S, self.b, self.o, self.u
        stall_deficits = None
        if self.aero_active:
            ag0, ag0_rate = self.gust_at(t)
            vdot = self.span * (qd[:f0] @ S[:f0])
            wdot = self.span * (qd[f0:f1] @ S[f0:f1])
            phi = q[f1:] @ S[f1:]
            phidot = qd[f1:] @ S[f1:]
            ur = np.maximum(u + self.lag_gain * vdot, 0.1 * u)
            ag, agr = self.gust_w * ag0, self.gust_w * ag0_rate
            w0 = ur * (self.theta0 + phi + ag) - wdot - 0.5 * b * phidot
            w1 = b * phidot
            alpha = w0 / ur
            circ_drive = o["lift_slope_per_rad"] * w0 + o["sigma_l"] * w1
            g_circ, g_lift, g_mom, g_drag = aero[0], aero[1], aero[3], aero[5]
            w0dot_na = ur * (phidot + agr)
            half_rho_c = 0.5 * self.rho * self.chord
            lift = half_rho_c * (ur * (g_circ + o["alpha_l"] * circ_drive + g_lift) + o["s_l"] * b * w0dot_na)
            mc4 = half_rho_c * self.chord * (
                ur * ur * self.polar["cm0"] + ur * g_mom + o["sigma_m_prime"] * b * w0dot_na + o["sigma_m"] * ur * w1
            )
            mea = mc4 + 0.25 * self.chord * lift
            drag = half_rho_c * (ur * ur * self.polar["cd0"] + ur * g_drag)
            dx[2 * n : 2 * n + na] = o["lambda_l"] * ur / b * ((1.0 - o["alpha_l"]) * circ_drive - g_circ)
            if self.lift_tilt:
                phi_in = self.theta0 + ag - wdot / u
                fw = lift * np.cos(phi_in) + drag * np.sin(phi_in)
                fv = lift * np.sin(phi_in) - drag * np.cos(phi_in)
            else:
                fw, fv = lift, -drag
            gw, gm = self.span * self.span * self.weight, self.span * self.weight
            force[:f0] = gw * (S[:f0] @ fv)
            force[f0:f1] = gw * (S[f0:f1] @ fw)
            force[f1:] = gm * (S[f1:] @ mea)
            if self.munk_volume > 0.0:
                phi_t = self.tip_f[f1:] @ q[f1:]
                wdot_t = self.tip_f[f0:f1] @ qd[f0:f1]
                alpha_b = self.theta0 + phi_t + self.gust_tip * ag0 - self.span * wdot_t / u
                force[f1:] += self.tip_f[f1:] * (self.rho * u * u * self.munk_volume * alpha_b)
            if np.any(np.abs(alpha) > self.polar["stall_angle_rad"]) or np.any(aero[1:] != 0.0):
                stall_deficits = (self.deficits(alpha), ur, w0dot_na)
        nl = np.zeros(n)
        for a, bb, k, tt in self.coupling:
            nl[a] += tt * q[bb] * q[k]
            nl[bb] += tt * q[a] * q[k]
            nl[k] += tt * q[a] * q[bb]
        qdd = self.minv @ (force - nl - self.kc @ x[: 2 * n])
        dx[n : 2 * n] = qdd
        if stall_deficits is not None:
            (dcl, dcm, dcd), ur, w0dot_na = stall_deficits
            wdd = self.span * (qdd[f0:f1] @ S[f0:f1])
            pdd = qdd[f1:] @ S[f1:]
            tau = b / ur
            w0dot = w0dot_na - wdd - 0.5 * b * pdd
            d2 = dcl * dcl
            stall = dx[2 * n + na :].reshape(AERO_STATES - 1, na)
            for m, (law, dc) in enumerate(
                zip((o["stall_lift"], o["stall_moment"], o["stall_drag"]), (dcl, dcm, dcd))
            ):
                aa = law["a0"] + law["a2"] * d2
                rr = (law["r0"] + law["r2"] * d2) ** 2
                ee = law["e2"] * d2
                g, gd = aero[1 + 2 * m], aero[2 + 2 * m]
                stall[2 * m] = gd
                stall[2 * m + 1] = (-(rr * ur * dc + ee * tau * w0dot) - aa * tau * gd - rr * g) / (tau * tau)
        return dx


def rk4(f, t0, x, h, steps):
    for i in range(steps):
        t = t0 + i * h
        k0 = f(t, x)
        k1 = f(t + 0.5 * h, x + 0.5 * h * k0)
        k2 = f(t + 0.5 * h, x + 0.5 * h * k1)
        k3 = f(t + h, x + h * k2)
        x = x + (h / 6.0) * (k0 + 2.0 * (k1 + k2) + k3)
    return x


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("data", help="the file `gustrig bench model --reference-data` wrote")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    try:
        with open(args.data) as fh:
            doc = json.load(fh)
        d, steps = doc["rhs"], int(doc["steps"])
        x0, x_end = np.array(d["x"]), np.array(doc["x_end"])
        rust_ns = float(doc["rust_ns_per_step"])
    except (OSError, ValueError, KeyError, TypeError) as e:
        sys.exit(f"{args.data}: not a reference data file: {e}")
    f = Rhs(d)
    h, t0, n = d["dt_s"], d["time_s"], d["n"]
    best, x = math.inf, None
    for _ in range(3):
        start = time.perf_counter()
        x = rk4(f, t0, x0, h, steps)
        best = min(best, time.perf_counter() - start)
    blocks = {"q": slice(0, n), "q_dot": slice(n, 2 * n), "aero": slice(2 * n, None)}
    diff = {
        k: float(np.max(np.abs(x[s] - x_end[s])) / max(np.max(np.abs(x_end[s])), 1e-300)) for k, s in blocks.items()
    }
    numpy_ns = 1e9 * best / steps
    out = {
        "steps": steps,
        "states": len(x0),
        "numpy_ns_per_step": numpy_ns,
        "rust_ns_per_step": rust_ns,
        "rust_instruction_set": doc.get("rust_instruction_set", "unknown"),
        "numpy_over_rust": numpy_ns / rust_ns,
        "max_relative_difference": diff,
    }
    if args.json:
        print(json.dumps(out))
    else:
        worst = max(diff.values())
        print(
            f"numpy reference: {numpy_ns:.0f} ns/step, rust {rust_ns:.0f} ns/step "
            f"({out['rust_instruction_set']}): rust is "
            f"{numpy_ns / rust_ns:.0f}x faster; end states after {steps} steps agree to {worst:.1e} "
            f"(q {diff['q']:.1e}, q_dot {diff['q_dot']:.1e}, aero {diff['aero']:.1e})"
        )
    if not all(v <= TOLERANCE for v in diff.values()):
        sys.exit(f"the numpy reference and the Rust model differ by more than {TOLERANCE:g}: {diff}")


if __name__ == "__main__":
    main()
