"""Time flatfall.plan against a plain scipy SLSQP formulation of the same problem.

The SLSQP version states the planner's problem directly in numpy: the same trajectory
family (theta, phi, theta3 polynomials meeting the boundary data, free Legendre
coefficients), psi by Gauss-Legendre quadrature, energy objective, theta3 range and the
f13_dot margin at the same samples, psi(tf) = psi_f as an equality. Run after
`pip install .`:

    python benches/planner_compare.py
"""

from __future__ import annotations

import statistics
import time

import numpy as np
from numpy.polynomial import legendre as L
from scipy.optimize import minimize

import flatfall


def hermite5(tau):
    h = np.stack(
        [
            1 - 10 * tau**3 + 15 * tau**4 - 6 * tau**5,
            tau - 6 * tau**3 + 8 * tau**4 - 3 * tau**5,
            0.5 * (tau**2 - 3 * tau**3 + 3 * tau**4 - tau**5),
            10 * tau**3 - 15 * tau**4 + 6 * tau**5,
            -4 * tau**3 + 7 * tau**4 - 3 * tau**5,
            0.5 * (tau**3 - 2 * tau**4 + tau**5),
        ]
    )
    return h


def channel_matrices(tau, r, n_free, T):
    """Value/rate rows of the Hermite part and of the free basis at tau (per second)."""
    eps = 1e-6

    def free(t):
        bump = (4 * t * (1 - t)) ** r
        return np.stack([bump * L.legval(2 * t - 1, np.eye(n_free)[k]) for k in range(n_free)])

    def herm(t):
        if r == 3:
            return hermite5(t)
        return np.stack(
            [1 - 3 * t**2 + 2 * t**3, t - 2 * t**2 + t**3, 3 * t**2 - 2 * t**3, -(t**2) + t**3]
        )

    val_h, val_f = herm(tau), free(tau)
    d_h = (herm(tau + eps) - herm(tau - eps)) / (2 * eps) / T
    d_f = (free(tau + eps) - free(tau - eps)) / (2 * eps) / T
    return val_h, val_f, d_h, d_f


class SlsqpProblem:
    def __init__(self, device, m, samples=100, degree=4, flat_margin=0.25):
        self.T = T = m.duration
        nf = degree + 1
        self.nf = nf
        a_mat, b_mat = device.A, device.B
        n = np.cross(b_mat[:, 0], b_mat[:, 1])
        n /= np.linalg.norm(n)
        self.a = a_mat @ n
        self.c = n @ b_mat[:, 2]
        self.K = -np.linalg.solve(b_mat, a_mat)
        s, e = m.start, m.end
        sr, er = m.start_rates, m.end_rates
        sa, ea = m.start_accels, m.end_accels
        self.psi0, self.psif = s[0], e[0]
        self.bnd = [
            np.array([s[1], sr[0] * T, sa[0] * T * T, e[1], er[0] * T, ea[0] * T * T]),
            np.array([s[2], sr[1] * T, sa[1] * T * T, e[2], er[1] * T, ea[1] * T * T]),
            np.array([s[3], sr[2] * T, e[3], er[2] * T]),
        ]
        x, w = np.polynomial.legendre.leggauss(8)
        nodes, weights = [], []
        for k in range(16):
            a0, b0 = k / 16, (k + 1) / 16
            nodes.append((a0 + b0) / 2 + (b0 - a0) / 2 * x)
            weights.append((b0 - a0) / 2 * w * T)
        self.quad = (np.concatenate(nodes), np.concatenate(weights))
        self.samples = 0.5 * (1 - np.cos(np.pi * (np.arange(samples) + 0.5) / samples))
        self.mq = [
            channel_matrices(self.quad[0], r, k, T) for r, k in ((3, nf), (3, nf), (2, nf + 2))
        ]
        self.ms = [
            channel_matrices(self.samples, r, k, T) for r, k in ((3, nf), (3, nf), (2, nf + 2))
        ]
        pre = flatfall.check(device, m)
        self.sign = np.sign(pre.f13_change)
        f_end = flat_margin * min(abs(pre.f13_dot[0]), abs(pre.f13_dot[1]))
        f_mid = flat_margin * abs(pre.f13_change) / T
        bump = 4 * self.samples * (1 - self.samples)
        self.required = np.maximum(f_end, f_mid * bump * bump)
        self.lo, self.hi = 0.0, np.pi / 2
        self.n = 3 * nf + 2

    def channels(self, z, mats):
        out = []
        offs = [0, self.nf, 2 * self.nf, self.n]
        for k in range(3):
            vh, vf, dh, df = mats[k]
            c = z[offs[k] : offs[k + 1]]
            out.append((self.bnd[k] @ vh + c @ vf, self.bnd[k] @ dh + c @ df))
        return out

    def f_terms(self, th, ph):
        a1, a2, a3 = self.a
        g = a1 * np.sin(ph) + a2 * np.cos(ph)
        h = a1 * np.cos(ph) - a2 * np.sin(ph)
        d = np.cos(th) * h + a3 * np.sin(th)
        dt = -np.sin(th) * h + a3 * np.cos(th)
        dp = -np.cos(th) * g
        return -g / d, -a3 / d, -self.c / d, self.c * dt / d**2, self.c * dp / d**2

    def speeds(self, z, mats):
        (th, thd), (ph, phd), (_, t3d) = self.channels(z, mats)
        f11, f12, f13, _, _ = self.f_terms(th, ph)
        psid = f11 * thd + f12 * phd + f13 * t3d
        ct, st, cp, sp = np.cos(th), np.sin(th), np.cos(ph), np.sin(ph)
        w0 = np.stack([ct * cp * psid + sp * thd, -ct * sp * psid + cp * thd, st * psid + phd])
        w = self.K @ w0
        return np.stack([w[0], w[1], t3d]), psid

    def energy(self, z):
        w, _ = self.speeds(z, self.mq)
        return float(np.sum(self.quad[1] * np.sum(w * w, axis=0)))

    def psi_end(self, z):
        _, psid = self.speeds(z, self.mq)
        return self.psi0 + float(np.sum(self.quad[1] * psid)) - self.psif

    def inequalities(self, z):
        (th, thd), (ph, phd), (t3, _) = self.channels(z, self.ms)
        _, _, _, f13t, f13p = self.f_terms(th, ph)
        f13d = f13t * thd + f13p * phd
        return np.concatenate(
            [t3 - self.lo, self.hi - t3, (self.sign * f13d - self.required) / self.required]
        )

    def solve(self):
        z0 = np.zeros(self.n)
        e0 = self.energy(z0)
        return minimize(
            lambda z: self.energy(z) / e0,
            z0,
            method="SLSQP",
            constraints=[
                {"type": "eq", "fun": self.psi_end},
                {"type": "ineq", "fun": self.inequalities},
            ],
            options={"maxiter": 500, "ftol": 1e-10},
        )


def median_time(fn, repeats):
    times = []
    result = None
    for _ in range(repeats):
        t = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), result


def main():
    device = flatfall.Device.paper_laptop()
    m = flatfall.Maneuver.paper_reversed()
    t_ff, plan = median_time(lambda: flatfall.plan(device, m), 20)
    r = plan.report
    print(
        f"flatfall.plan: median {t_ff * 1e3:.2f} ms over 20 solves; "
        f"{r.iterations} SCP iterations, "
        f"{r.qp_solves} QPs, {r.qp_iterations} Clarabel iterations, "
        f"{r.qp_time / r.qp_solves * 1e3:.3f} ms per QP; energy {r.energy:.6e}"
    )
    prob = SlsqpProblem(device, m)
    t_sq, res = median_time(prob.solve, 3)
    e = prob.energy(res.x)
    viol = min(0.0, prob.inequalities(res.x).min())
    print(
        f"scipy SLSQP:   median {t_sq * 1e3:.2f} ms over 3 solves; success={res.success} "
        f"({res.message}), {res.nit} iterations; energy {e:.6e}, psi(tf) error "
        f"{np.degrees(prob.psi_end(res.x)):.2e} deg, worst normalised violation {viol:.2e}"
    )
    print(f"ratio SLSQP / flatfall: {t_sq / t_ff:.1f}x")


if __name__ == "__main__":
    main()
