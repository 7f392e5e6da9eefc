"""Pressure sensor to measured contact, on SYNTHETIC frames with known blobs (thesis §3.2.3–3.2.4).

A Tekscan 3005E-like sensor (78 × 31 sensels of 5.08 mm, tapered knee end) on
the posterior right thigh records a synthetic flatfoot-squat-like descent at
64 Hz: a thigh–calf blob appears at 122° of knee flexion and grows to the
maximum angle (150°), a heel–gluteal blob appears at 140°, and the raw 8-bit
frames carry scattered 1–3 count noise and one small artefact. The script

1. writes the raw frames as an ASCII export and reads them back,
2. calibrates them with a power law (exponent 1.05, scale 0.6 kPa),
3. masks the regions automatically at the max-flexion frame, and computes
   per-frame force, area, centre of force and the onset (mean + 2 SD at 110°),
4. places the sensor on the thigh (Figure 3.6) from four digitised points,
   with the thigh dimensions of the generic hkf model, and builds the
   ``MeasuredContact`` of each region,
5. writes a figure and a per-frame CSV, and prints a summary with the injected
   blob forces and contact start next to the recovered ones.

Usage: python examples/pressure_example.py [--out DIR]   (default: a new temporary folder)
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from hkf import pressure as P  # noqa: E402
from hkf.io import TimeSeries, write_csv  # noqa: E402
from hkf.kinematics import Pose  # noqa: E402
from hkf.model import build_model  # noqa: E402

RATE = 64.0  # Hz, §3.2.3
SHAPE = (78, 31)
PITCH = (0.00508, 0.00508)  # m
CAL = P.PowerCalibration(exponent=1.05, scale_kpa=0.6, sensor="3005E synthetic")


def synthetic_trial(rng):
    """Knee flexion (rad), raw frames (counts) and the noise-free injected pressure of each blob (Pa)."""
    t = np.arange(int(4.0 * RATE)) / RATE
    deg = np.where(t < 3.0, 75.0 * (1 - np.cos(np.pi * t / 3.0)), 150.0)  # 0 -> 150° in 3 s, then hold
    rows, cols = np.meshgrid(np.arange(SHAPE[0]), np.arange(SHAPE[1]), indexing="ij")

    def blob(r0, c0, sr, sc, peak_kpa):
        shape = np.exp(-0.5 * (((rows - r0) / sr) ** 2 + ((cols - c0) / sc) ** 2))
        return np.where(shape > 0.05, peak_kpa * 1e3 * shape, 0.0)

    tc_grow = np.clip((deg - 122.0) / 28.0, 0, 1)
    hg_grow = np.clip((deg - 140.0) / 10.0, 0, 1)
    tc = tc_grow[:, None, None] * blob(12, 15, 5.0, 6.0, 40.0)  # ≈ 6 cm from the knee end
    hg = hg_grow[:, None, None] * blob(66, 13, 1.6, 2.0, 25.0)  # ≈ 33.5 cm
    raw = np.rint(CAL.raw(tc + hg))
    # injected pressure is what the rounded counts encode (noise-free)
    tc_in = np.where(tc > 0, CAL.pressure_pa(raw), 0.0) * (tc >= hg)
    hg_in = np.where(hg > 0, CAL.pressure_pa(raw), 0.0) * (hg > tc)
    noise = rng.random(raw.shape) < 0.01
    raw += noise * rng.integers(1, 4, raw.shape)
    raw[:, 40:42, 27] += (deg > 130)[:, None] * 6  # a two-sensel artefact
    sensing = np.ones(SHAPE, bool)
    for r in range(6):  # tapered knee end: corners do not sense
        sensing[r, : 6 - r] = sensing[r, SHAPE[1] - 6 + r:] = False
    raw *= sensing
    return np.radians(deg), raw, tc_in, hg_in, sensing


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=None, help="output folder (default: a new temporary folder)")
    args = parser.parse_args(argv)
    out = args.out or Path(tempfile.mkdtemp(prefix="hkf_pressure_"))
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(7)

    # 1–2. raw export -> frames -> pressure
    angle, raw, tc_in, hg_in, sensing = synthetic_trial(rng)
    export = P.write_pressure_frames(
        out / "synthetic_3005E.asf",
        P.PressureFrames(raw, RATE, PITCH, "raw", sensing=sensing, sensor=CAL.sensor),
    )
    frames = P.counts_to_pressure(P.read_pressure_frames(export), CAL)

    # 3. masks at max flexion, loads, onset
    trial = P.analyse_pressure_trial(frames, angle)
    tc, hg = trial.regions["thigh_calf"], trial.regions["heel_gluteal"]

    # 4. sensor on the posterior thigh (Figure 3.6); standing thigh pose: femur axes = lab axes
    model = build_model()
    kjc = model.spec.landmarks["knee_joint_centre"][1]  # femur frame, m
    depth = P.posterior_depth_m(0.54, 0.41)  # Table 4-1 mean mid- and distal-thigh circumferences, m
    standing = Pose(np.eye(3)[None], np.array([[0.0, 0.92, 0.09]]))
    # reference points near the sensor corners, digitised 1 cm behind the assumed plane (skin curvature)
    s_ref = np.array([[0.01, 0.01], [0.01, 0.15], [0.38, 0.01], [0.38, 0.15]])
    on_thigh = np.column_stack([np.full(4, -depth - 0.01), kjc[1] + 0.01 + s_ref[:, 0], 0.075 - s_ref[:, 1]])
    digitised = on_thigh + standing.origin[0] + rng.normal(scale=0.001, size=(4, 3))
    placement = P.posterior_thigh_placement(s_ref, digitised, standing, depth)
    contacts = P.measured_contacts(trial, placement, source="synthetic 3005E on the posterior thigh")

    # 5. outputs
    k = trial.max_frame
    area_sensel = frames.sensel_area_m2
    print(f"output folder: {out}")
    print(f"frames: {frames.n_frames} of {frames.shape[0]}×{frames.shape[1]} sensels at {frames.rate_hz:g} Hz")
    onset = trial.onset
    onset_text = f"{np.degrees(onset.knee_flexion_rad):.1f}° (frame {onset.frame})" if onset.detected else "none"
    first = int(np.flatnonzero(tc_in.sum(axis=(1, 2)) > 0)[0])
    print(f"onset {onset_text}, threshold {onset.threshold_n:.2f} N; max angle {np.degrees(trial.max_angle_rad):.1f}°")
    print(f"  (injected contact starts at {np.degrees(angle[first]):.1f}°, frame {first}: a single noisy frame "
          "above the threshold triggers the thesis criterion)")
    print(f"at max angle: raw total {trial.sensor.force_n[k]:.1f} N, masked total {trial.total_force_n[k]:.1f} N")
    for region, loads, injected in (("thigh_calf", tc, tc_in), ("heel_gluteal", hg, hg_in)):
        mc = contacts[region]
        cof_from_kjc = 1e3 * (mc.centre_m[k, 1] - kjc[1])
        print(f"  {region:12s} force {loads.force_n[k]:6.2f} N (injected {injected[k].sum() * area_sensel:6.2f} N), "
              f"area {1e4 * loads.area_m2[k]:6.2f} cm², CoF {cof_from_kjc:5.0f} mm from the KJC along the femur")
    print(f"placement: {placement.method}; fit RMS {1e3 * placement.rms_residual_m:.1f} mm")

    columns = np.column_stack([
        np.degrees(angle), trial.sensor.force_n, trial.total_force_n, tc.force_n, hg.force_n,
        1e4 * tc.area_m2, 1e4 * hg.area_m2,
    ])
    labels = ("knee_flexion", "sensor_force", "masked_force", "tc_force", "hg_force", "tc_area", "hg_area")
    units = ("deg", "N", "N", "N", "N", "cm2", "cm2")
    write_csv(out / "pressure_per_frame.csv", TimeSeries(frames.time_s, labels, columns, RATE, units))

    fig, (ax_map, ax_force) = plt.subplots(1, 2, figsize=(10, 5), gridspec_kw={"width_ratios": [1, 2]})
    image = ax_map.imshow(frames.values[k] / 1e3, cmap="viridis", origin="upper")
    for region, colour in (("thigh_calf", "white"), ("heel_gluteal", "red")):
        ax_map.contour(trial.regions[region].mask, levels=[0.5], colors=colour, linewidths=1)
    ax_map.set_title(f"frame {k} (max angle), kPa")
    fig.colorbar(image, ax=ax_map, shrink=0.8)
    deg = np.degrees(angle)
    descent = slice(0, k + 1)
    ax_force.plot(deg[descent], trial.sensor.force_n[descent], color="0.6", label="sensor (raw total)")
    ax_force.plot(deg[descent], trial.total_force_n[descent], color="black", label="masked total")
    ax_force.plot(deg[descent], tc.force_n[descent], label="thigh–calf")
    ax_force.plot(deg[descent], hg.force_n[descent], label="heel–gluteal")
    ax_force.axhline(onset.threshold_n, color="tab:red", lw=0.8, ls="--", label="onset threshold")
    if onset.detected:
        ax_force.plot(deg[onset.frame], trial.total_force_n[onset.frame], "o", mfc="none", color="tab:red")
    ax_force.set_xlim(90.0, deg.max() + 2.0)
    ax_force.set_xlabel("knee flexion (°)")
    ax_force.set_ylabel("force (N)")
    ax_force.legend(fontsize=8)
    fig.suptitle("SYNTHETIC pressure trial")
    fig.tight_layout()
    fig.savefig(out / "pressure_example.png", dpi=90)
    plt.close(fig)
    print(f"wrote {export.name}, pressure_per_frame.csv, pressure_example.png")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
