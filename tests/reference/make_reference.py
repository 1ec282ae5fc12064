"""An independent reference for hhra's tests: I_E of all 23 parameters under Table 2's nine
conditions and φ2 at a few times, from scipy's DOP853 on a right-hand side written here
from MODEL.md (not from hhra's code), with complex-step derivatives.

Run once (it takes a few minutes), from the repository root:

    python3 -m venv /tmp/refvenv
    /tmp/refvenv/bin/pip install numpy==2.2.6 scipy==1.15.3
    /tmp/refvenv/bin/python tests/reference/make_reference.py

It writes tests/reference/ie.csv (condition,name,ie_rad_s,ie_rad_s_loose) and
tests/reference/phi2.csv (condition,t_s,phi2_rad,phi2_rad_loose). The `_loose` columns are
the same computation at a 10x looser tolerance, so that the files say how far the reference
itself has converged.

Method. The relative sensitivities s_j = α_j ∂x/∂α_j are integrated as components of one
real system with the state, y = [x, s_1, …, s_23] (6 + 138 components), so that DOP853's
step control sees them (a control on the state alone leaves them far off). Their rates
ṡ_j = (∂f/∂x) s_j + α_j ∂f/∂α_j (eq. 20) are the imaginary part of f at x + i h s_j and
α + i h α_j e_j, divided by h (complex step, h = 1e-20): no Jacobian is written by hand and
no difference is taken, so the rates are exact to round-off. Branches (x_v ≥ 0, the sign of
Δ) are taken on real parts and the signed root is continued analytically,
sign(Re Δ)·√(sign(Re Δ)Δ), so the imaginary part carries the derivative through every
branch. I_E = ∫|λ_1 δα| dt = 0.1 ∫|s_1| dt (eq. 23, δα = 10% of α) by Simpson's rule on a
1 µs grid of DOP853's dense output. Tolerances: rtol, and atol = rtol × (1 rad, 10 rad/s,
1e-4 m, 1e-2 m/s, p_s, p_s) for each state and each s_j.
"""

import csv
import math
import os
import sys
import time
import tomllib

import numpy as np
from scipy.integrate import solve_ivp

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))

# Table 1's order (α1..α23), the keys of data/params/paper.toml
KEYS = ["J1", "J2", "S1", "S2", "psi1", "psi2", "mu1", "mu2", "d1", "d2", "m1", "A_p",
        "phi2_max", "phi20", "beta_e", "C_ip", "K_d", "p_s", "p_0", "omega", "zeta",
        "K_axv", "K_p"]
DEGREES = {"psi1", "psi2", "phi2_max", "phi20"}
TABLE2 = [(45, 0), (90, 0), (135, 0), (45, 100), (90, 100), (135, 100),
          (45, 200), (90, 200), (135, 200)]
PHI2_TIMES = [0.005, 0.02, 0.05, 0.1, 0.15, 0.2, 0.3]
H = 1e-20


def load_params():
    with open(os.path.join(ROOT, "data/params/paper.toml"), "rb") as f:
        p = tomllib.load(f)
    alpha = np.array([math.radians(p[k]) if k in DEGREES else float(p[k]) for k in KEYS])
    return alpha, p


def signed_root(d):
    """sign(Re Δ)·√(sign(Re Δ)·Δ), analytic in the imaginary part."""
    s = np.where(d.real >= 0.0, 1.0, -1.0)
    return s * np.sqrt(s * d)


def make_rhs(a, aux, u, t_l):
    """f(x) of MODEL.md for the copies in the columns of `a` (23 × m, complex)."""
    (J1, J2, S1, S2, psi1, psi2, mu1, mu2, d1, d2, m1, Ap, phi2max, phi20, beta, Cip,
     Kd, ps, p0, omega, zeta, Kaxv, Kp) = a
    Q1 = 2 * (np.cos(psi1) + mu1 * np.sin(psi1)) / (d1 * (np.sin(psi1) - mu1 * np.cos(psi1)))
    Q2 = 2 * (np.cos(psi2) + mu2 * np.sin(psi2)) / (d2 * (np.sin(psi2) - mu2 * np.cos(psi2)))
    A = Q1 * (J1 * S2 / (S1 + S2) + J2) + Q2 * J2 + m1 * S1 * S2 / (2 * np.pi * (S1 + S2))
    B = (Q1 + Q2) * aux["B_l"]
    C = (Q1 + Q2) * aux["K_l"]
    D = (Q1 * (aux["T_f13"] + aux["T_b1"] + aux["T_b2"] + t_l)
         + Q2 * (aux["T_b1"] + aux["T_b2"] + t_l) + aux["f_13"])
    Gamma = Ap * S1 * S2 / (2 * np.pi * (S1 + S2))
    Cep, Vg1, Vg2 = aux["C_ep"], aux["V_g1"], aux["V_g2"]
    m = a.shape[1]

    def rhs(_t, y):
        x1, x2, x3, x4, x5, x6 = y.reshape(6, m)
        dx2 = (-B * x2 - C * x1 + Ap * x5 - Ap * x6 - D) / A
        dx4 = omega**2 * Kp * Kaxv * (u - x1) - 2 * zeta * omega * x4 - omega**2 * x3
        open_pos = x3.real >= 0.0
        d1_ = np.where(open_pos, ps - x5, x5 - p0)
        d2_ = np.where(open_pos, x6 - p0, ps - x6)
        q1 = Kd * x3 * signed_root(d1_)
        q2 = Kd * x3 * signed_root(d2_)
        V1 = Vg1 + Gamma * (phi20 + x1)
        V2 = Vg2 + Gamma * (phi2max - phi20 - x1)
        dx5 = beta / V1 * (q1 - (Cip + Cep) * x5 + Cip * x6 - Gamma * x2)
        dx6 = beta / V2 * (-q2 - (Cip + Cep) * x6 + Cip * x5 + Gamma * x2)
        return np.concatenate([x2, dx2, x4, dx4, dx5, dx6])

    return rhs


def run(condition, alpha, aux, rtol):
    amp_deg, t_l = TABLE2[condition - 1]
    u = math.radians(amp_deg)
    n = len(KEYS)
    a = np.tile(alpha.astype(complex)[:, None], (1, n))
    a[np.arange(n), np.arange(n)] += 1j * H * alpha
    f = make_rhs(a, aux, u, t_l)

    def rhs(t, y):
        x, sens = y[:6], y[6:].reshape(n, 6)  # sens[j] = s_j
        z = (x[:, None] + 1j * H * sens.T).reshape(-1)  # 6 × n, copy j in column j
        fz = f(t, z).reshape(6, n)
        return np.concatenate([fz[:, 0].real, (fz.imag / H).T.reshape(-1)])

    scale = np.tile([1.0, 10.0, 1e-4, 1e-2, alpha[17], alpha[17]], n + 1)
    sol = solve_ivp(rhs, (0.0, 0.3), np.zeros(6 * (n + 1)), method="DOP853", rtol=rtol,
                    atol=rtol * scale, dense_output=True)
    if not sol.success:
        raise RuntimeError(f"condition {condition}: {sol.message}")
    grid = np.linspace(0.0, 0.3, 300_001)
    y = sol.sol(grid)
    s1 = y[6::6]  # s_{j,1}: the φ2 component of each parameter's relative sensitivity
    g = np.abs(0.1 * s1)
    # Simpson's rule (300,000 intervals): the trapezoid's (ωh)²/12 would be 2e-5 of the
    # 2.6 kHz ringing; at the kinks of |s_1| either rule is O(h²) locally
    dt = grid[1] - grid[0]
    w = np.ones(grid.size)
    w[1:-1:2], w[2:-1:2] = 4.0, 2.0
    ie = dt / 3.0 * (g @ w)
    phi2 = sol.sol(np.array(PHI2_TIMES))[0]
    return ie, phi2, sol.t.size


def main():
    alpha, p = load_params()
    aux = {k: float(p[k]) for k in ["V_g1", "V_g2", "C_ep", "B_l", "K_l", "T_f13", "T_b1",
                                    "T_b2", "f_13"]}
    # scipy's DOP853 underflows its step at a Δ = 0 crossing of condition 4 at rtol 1e-11
    tight, loose = 1e-10, 1e-9
    ie_rows, phi_rows = [], []
    for c in range(1, 10):
        start = time.time()
        ie, phi2, steps = run(c, alpha, aux, tight)
        ie_l, phi2_l, _ = run(c, alpha, aux, loose)
        print(f"condition {c}: {steps} steps, {time.time() - start:.1f} s", file=sys.stderr)
        for k, name in enumerate(KEYS):
            ie_rows.append([c, name, f"{ie[k]:.12e}", f"{ie_l[k]:.12e}"])
        for t, v, vl in zip(PHI2_TIMES, phi2, phi2_l):
            phi_rows.append([c, t, f"{v:.15e}", f"{vl:.15e}"])
    with open(os.path.join(HERE, "ie.csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["condition", "name", "ie_rad_s", "ie_rad_s_loose"])
        w.writerows(ie_rows)
    with open(os.path.join(HERE, "phi2.csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["condition", "t_s", "phi2_rad", "phi2_rad_loose"])
        w.writerows(phi_rows)


if __name__ == "__main__":
    main()
