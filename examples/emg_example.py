"""EMG to %MVC envelopes, surface-vs-fine-wire metrics and model comparison, on SYNTHETIC signals.

Thesis §4.2.3–4.2.4 and §5.2.7/§6.2.1. Three synthetic participants perform
three repetitions of a 6 s squat (step on at 0.5 s, descent to the plateau at
3.5 s, hold). Raw EMG at 2100 Hz is Gaussian noise whose amplitude follows a
known activation of the fine-wire vastus intermedius (VI) and of three surface
vastii (VL, RF, VM), recorded with the 14 ms telemetry delay of the thesis'
wireless system; a leg-extension MVC trial gives the references. The script

1. writes one trial as CSV and reads it back (``read_emg``),
2. removes the delay, makes the 2 Hz single-pass linear envelope and %MVC,
3. time-normalises the descent phase to 0–100 %,
4. reports RMSD and quadratic R² of each surface site against VI, averaged
   over participants (Table 4-2 layout; criteria < 10 %MVC and > 0.85),
5. compares synthetic model element forces of the generic hkf model (mean % of
   maximal force per muscle, with and without contact) with %MVC and plots both.

Usage: python examples/emg_example.py [--out DIR]   (default: a new temporary folder)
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

from hkf import emg as E  # noqa: E402
from hkf.io import TimeSeries, write_csv  # noqa: E402
from hkf.model import build_model  # noqa: E402

RATE = 2100.0  # Hz, §4.2.3
DURATION = 6.0  # s
PHASE = (0.5, 3.5)  # descent: step-on to knee-flexion plateau, s
SITES = ("VI", "VL", "RF", "VM")  # VI is the fine-wire reference


def activation(t, site, gain, shift):
    """Synthetic activation (fraction of MVC) of one site over a squat."""
    s = np.clip((t - PHASE[0] - shift) / (PHASE[1] - PHASE[0]), 0.0, 1.0)  # descent progress
    hold = t > PHASE[1] + shift
    vi = 0.05 + 0.40 * s**2 - 0.15 * hold
    shapes = {
        "VI": vi,
        "VL": 0.8 * vi + 0.03,
        "VM": 0.9 * vi + 0.05 * np.sin(np.pi * s),
        "RF": 0.05 + 0.25 * np.sin(np.pi * s) + 0.05 * hold,
    }
    return gain * shapes[site]


def raw_emg(t, levels, rng, mvc_mv=1.5):
    """Noise with the given amplitude (fraction of MVC) per column, delayed by the telemetry, in mV."""
    delayed = np.column_stack([np.interp(t - E.THESIS_DELAY_S, t, level) for level in levels.T])
    return mvc_mv * (delayed * rng.standard_normal(delayed.shape) + 0.005 * rng.standard_normal(delayed.shape))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=None, help="output folder (default: a new temporary folder)")
    args = parser.parse_args(argv)
    out = args.out or Path(tempfile.mkdtemp(prefix="hkf_emg_"))
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(11)
    t = np.arange(int(DURATION * RATE)) / RATE
    units = ("mV",) * len(SITES)

    # MVC: isometric leg extension, ramp to full effort for 2 s (Appendix B)
    effort = np.clip(np.minimum(t - 1.0, 5.0 - t), 0.0, 1.0)
    mvc = {"leg_extension": TimeSeries(t, SITES, raw_emg(t, np.column_stack([effort] * 4), rng), RATE, units)}

    reference, proxies, first = {}, {s: {} for s in SITES[1:]}, None
    for p in ("P01", "P02", "P03"):
        gain, curves = rng.uniform(0.8, 1.2), []
        for rep in range(3):
            levels = np.column_stack([activation(t, s, gain, rng.normal(0, 0.05)) for s in SITES])
            task = TimeSeries(t, SITES, raw_emg(t, levels, rng), RATE, units, source=f"{p} rep {rep + 1}")
            if first is None:  # 1. one trial through a CSV file
                csv = write_csv(out / "P01_squat_1.csv", task)
                task = E.read_emg(csv, {s: s for s in SITES}, rate_hz=RATE)
            percent_mvc = E.process_emg(task, mvc, delay_s=E.THESIS_DELAY_S)  # 2.
            first = first or percent_mvc
            percent, curve = E.time_normalise(percent_mvc.time_s, percent_mvc.data, *PHASE)  # 3.
            curves.append(curve)
        curves = np.array(curves)  # (reps, 101, sites)
        reference[p] = curves[:, :, 0]
        for j, s in enumerate(SITES[1:], start=1):
            proxies[s][p] = curves[:, :, j]

    # 4. surface vs fine-wire (Table 4-2 layout)
    print(f"output folder: {out}")
    print("surface site vs fine-wire VI, descent, mean (SD) over 3 participants:")
    for s in SITES[1:]:
        c = E.compare_sites(reference, proxies[s])
        ok_rmsd, ok_r2 = c.meets()
        print(f"  {s}: RMSD {c.rmsd_mean:5.1f} ({c.rmsd_sd:4.1f}) %MVC {'<' if ok_rmsd else '≥'} 10, "
              f"R² {c.r2_mean:4.2f} ({c.r2_sd:4.2f}) {'>' if ok_r2 else '≤'} 0.85")

    # 5. model vs EMG: synthetic element forces of the generic model at 100 Hz
    model = build_model()
    mus = model.muscles
    ub = mus.max_force_n(30.0)
    tm = np.arange(0.0, DURATION, 0.01)
    names = {s: E.EMG_MUSCLES[s] for s in SITES}
    conditions = {}
    for condition, relief in (("with contact", 0.8), ("without contact", 1.0)):
        a = np.zeros((len(tm), mus.n_elements))
        for s, name in names.items():
            k = mus.muscle_names.index(name)
            elements = np.flatnonzero(mus.muscle_index == k)
            deep = np.clip((tm - 2.5) / 1.0, 0.0, 1.0)  # contact unloads the extensors in deep flexion
            level = activation(tm, s, 1.1, 0.1) * (1 - (1 - relief) * deep)
            a[:, elements] = level[:, None] * rng.uniform(0.9, 1.1, len(elements))
        conditions[condition] = E.muscle_percent_max(a * ub, ub, mus.muscle_index, mus.muscle_names)
    comparison = E.compare_model_to_emg(first, tm, conditions, PHASE)
    print("model % Max vs %MVC (P01, repetition 1), RMSD:")
    for s in SITES:
        print(f"  {s} ({names[s]}): " + ", ".join(f"{c} {comparison.rmsd[c][s]:.1f}" for c in conditions))
    E.plot_model_vs_emg(comparison, out / "model_vs_emg.png", title="SYNTHETIC model vs EMG, descent")

    fig, ax = plt.subplots(figsize=(6, 4))
    for j, s in enumerate(SITES):
        ax.plot(percent, (reference["P01"] if j == 0 else proxies[s]["P01"]).mean(axis=0),
                lw=2 if j == 0 else 1, label=f"{s}{' (fine-wire)' if j == 0 else ''}")
    ax.set_xlabel("% of descent")
    ax.set_ylabel("%MVC")
    ax.set_title("SYNTHETIC P01, mean of 3 repetitions")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "emg_sites.png", dpi=90)
    plt.close(fig)
    print("wrote P01_squat_1.csv, emg_sites.png, model_vs_emg.png")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
