#!/usr/bin/env python3
"""What a single-fault correction could reach, on a model of the accelerometer errors alone.

Issue 12 asks for 95 % of single faults at floor; the shipped scheme reaches 91.0 % and a
perfect instant exclusion 92.2 % (`exclusion-ceiling.sh`, on the flights). A correction made
from the parity residual of the moment is an exclusion; this asks whether an estimator that
also uses the error model -- the six sensors' Gauss-Markov drifts, seen in the parity space
before the onset and tracked after it -- could do better.

The model: the GTO scenario's sensors (white noise 20 ug/rtHz, bias instability 10 ug with
a 300-s correlation time), in 0.1-s bins over 1150 s of burn; the hexad's H; one fault on a
random sensor from a random onset in 60-600 s -- a bias (300-10 000 ug) or a scale error
(300-10 000 ppm of a thrust acceleration rising 10 -> 40 m/s^2 along the body axis). The
navigation error is the least-squares solution's error along the body axis, integrated
into a velocity error; its scale to apogee km is set so that the fault-free twin's median
is the campaign's 1.93 km, and "at floor" is the campaign's rule, |with| <= |twin| + 2 km.

Two corrections of the same runs:
- exclusion from the onset (the flights' ceiling, for comparison with the model);
- a Kalman filter of seven states (the six drifts and the fault) on the parity residual,
  which knows the faulty sensor (the scheme's isolation is right in 99.7 % of singles) and
  switches the fault on at the onset: the true one, one `late` seconds after it, or `ml`,
  the maximum-likelihood change point of the residual along the sensor's parity direction
  over the 20 s around the onset (what a detection would back-date it to). Its running
  estimate corrects the sensor from 1 s after that.

This is a model, not the flight: no gyro or navigation error, no thrust profile but a ramp,
no weigher before the correction. It only says where the information lies.

    python3 docs/campaign/drift-bound.py SEED RUNS [bias|scale] [ONSET]   # needs numpy
"""
import sys

import numpy as np

rng = np.random.default_rng(int(sys.argv[1]))
runs = int(sys.argv[2])
mode = sys.argv[3] if len(sys.argv) > 3 else "bias"
onset = sys.argv[4] if len(sys.argv) > 4 else "0"

cone = np.arccos(1 / np.sqrt(3))
azimuth = np.radians(60 * np.arange(6))
H = np.stack([np.full(6, np.cos(cone)), np.sin(cone) * np.cos(azimuth), np.sin(cone) * np.sin(azimuth)], 1)
H_pinv = np.linalg.pinv(H)
U, _, _ = np.linalg.svd(np.eye(6) - H @ H_pinv)
V = U[:, :3]  # an orthonormal basis of the parity space: the residual projector is V Vᵀ

dt_s, burn_s = 0.1, 1150.0
bins = int(burn_s / dt_s)
tau_s, bias_instability_ug = 300.0, 10.0
white_ug = 20.0 / np.sqrt(dt_s)  # the white noise's mean over one bin
phi = np.exp(-dt_s / tau_s)
F = np.eye(7)
F[:6, :6] *= phi
Q = np.zeros((7, 7))
Q[:6, :6] = np.eye(6) * bias_instability_ug**2 * (1 - phi**2)
R = np.eye(3) * white_ug**2
thrust_mps2 = 10.0 + 30.0 * np.arange(bins) / bins

kalman, exclusion, twins, onset_errors = [], [], [], []
for first in range(0, runs, 250):
    m = min(250, runs - first)
    k = rng.integers(0, 6, m)
    i0 = (rng.uniform(60, 600, m) / dt_s).astype(int)
    regressor = H[k, 0][:, None] * thrust_mps2[None, :] if mode == "scale" else np.ones((m, bins))
    # a bias in ug; a scale error in ug per m/s^2 of input (1 ppm of 1 m/s^2 = 0.102 ug)
    size = rng.uniform(300, 10000, m) if mode == "bias" else rng.uniform(30.6, 1020, m)
    drift = rng.normal(0, bias_instability_ug, (m, 6))
    errors = np.empty((m, bins, 6))
    for i in range(bins):
        errors[:, i] = drift
        drift = phi * drift + rng.normal(0, bias_instability_ug * np.sqrt(1 - phi**2), (m, 6))
    errors += rng.normal(0, white_ug, (m, bins, 6))
    fault = np.where(np.arange(bins)[None, :] >= i0[:, None], size[:, None] * regressor, 0.0)
    parity = errors @ V + fault[:, :, None] * V[k][:, None, :]
    if onset == "ml":
        i_on = np.empty(m, int)
        for j in range(m):
            direction = V[k[j]]
            y = (parity[j] @ direction / (direction @ direction))[i0[j] - 100 : i0[j] + 100]
            c = np.cumsum(y)
            n = len(y)
            t = np.arange(1, n)
            score = t * (n - t) / n * (c[:-1] / t - (c[-1] - c[:-1]) / (n - t)) ** 2
            i_on[j] = i0[j] - 100 + 1 + int(np.argmax(score))
    else:
        i_on = i0 + int(round(float(onset) / dt_s))
    x = np.zeros((m, 7))
    P = np.zeros((m, 7, 7))
    P[:, :6, :6] = np.eye(6) * bias_instability_ug**2
    P[:, 6, 6] = 1e10
    estimate = np.zeros((m, bins))
    for i in range(bins):
        x = x @ F.T
        P = F @ P @ F.T + Q
        column = (V[k] * ((i >= i_on) * regressor[:, i])[:, None])[:, :, None]
        Hm = np.concatenate([np.broadcast_to(V.T, (m, 3, 6)), column], 2)
        gain = P @ Hm.transpose(0, 2, 1) @ np.linalg.inv(Hm @ P @ Hm.transpose(0, 2, 1) + R)
        x = x + np.einsum("mij,mj->mi", gain, parity[:, i] - np.einsum("mij,mj->mi", Hm, x))
        P = P - gain @ Hm @ P
        estimate[:, i] = x[:, 6]
    axis_error = (errors @ H_pinv.T)[:, :, 0]
    twin = axis_error.sum(1) * dt_s
    for j in range(m):
        left = fault[j] - estimate[j] * regressor[j]
        left[: i_on[j] + 10] = 0  # excluded until the correction applies
        kalman.append(twin[j] + H_pinv[0, k[j]] * left.sum() * dt_s)
        keep = [s for s in range(6) if s != k[j]]
        excluded = axis_error[j].copy()
        excluded[i0[j] :] = (errors[j, i0[j] :][:, keep] @ np.linalg.pinv(H[keep]).T)[:, 0]
        exclusion.append(excluded.sum() * dt_s)
    twins.append(twin)
    onset_errors.append(i_on - i0)

twin = np.concatenate(twins)
km = 1.93 / np.median(np.abs(twin))
if onset == "ml":
    e = np.concatenate(onset_errors)
    print(f"onset found to the bin in {np.mean(e == 0) * 100:.1f} % of runs, at worst {np.max(np.abs(e))} bin(s) off")
for name, v in (("Kalman filter on the drift model", kalman), ("exclusion from the onset", exclusion)):
    v = np.array(v)
    at_floor = np.abs(v) <= np.abs(twin) + 2.0 / km
    off = np.abs(v - twin) * km
    print(
        f"{mode}, onset {onset}: {name:33s} at floor {at_floor.sum()} of {len(v)} ({at_floor.mean() * 100:.1f} %), "
        f"|with - twin| p50 {np.median(off):.2f} km, p95 {np.quantile(off, 0.95):.2f} km"
    )
