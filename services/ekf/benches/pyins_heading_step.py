#!/usr/bin/env python3
"""What moves pyins's heading at its first fixes: `pyins_anchor.py` run on the first seconds of
a strapsim `aided` run with the initial state changed one error at a time, and the heading
error's change at the fix of t = 1 s (and its value at later times) printed per case.

    target/pyins-venv/bin/python services/ekf/benches/pyins_heading_step.py RUN [RUN...]

RUN is a run folder of the `aided` scenario with truth.csv, nav_aided.csv, gnss.csv and
imu_clean.csv (`strapsim run aided --offline --seed N --out RUN --record
truth,nav/aided,gnss,imu/clean`). The cases (the initial state is row 0 of nav_aided.csv,
which holds the filter's drawn initial errors):

    a  the original start, position and velocity fixes
    b  the initial velocity error zeroed (row 0's velocity replaced by the truth's)
    c  the initial velocity error mirrored (truth − error)
    d  the original start, position fixes only (--position-only)
    e  the initial heading error mirrored
    f  the initial velocity error along track (north) only
    g  the initial velocity error across track (east) only
    h  the original start, pyins's filter with its covariance re-expressed after each closed-loop
       correction (see `reexpressing_filter`)

The files are cut at --until seconds and written to a temporary folder; the run folder is not
changed.
"""

import argparse
import contextlib
import io
import os
import sys
import tempfile

import pandas as pd

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import pyins_anchor  # noqa: E402

VEL = ["vel_n_m_s", "vel_e_m_s", "vel_d_m_s"]


def wrap(x):
    return (x + 180.0) % 360.0 - 180.0


def reexpressing_filter():
    """pyins's `run_feedback_filter` with one change. Its velocity-error state is
    `δv' = δv − [V×] φ` with V the INS's current velocity (`InsErrorModel.transform_to_output`),
    so a closed-loop correction that moves V by ΔV changes what the state means: the same
    error is `δv'_new = δv'_old − [ΔV×] φ`. pyins keeps P as it is there; this version applies
    that Jacobian, P ← J P Jᵀ with J = I − [ΔV×] in the (δv', φ) block, at every correction."""
    import inspect
    import textwrap

    from pyins import filters

    src = textwrap.dedent(inspect.getsource(filters.run_feedback_filter))
    old = ("            integrator.set_pva(\n"
           "                error_model.correct_pva(integrator.get_pva(), x[ins_block]))\n")
    new = ("            _old = integrator.get_pva()\n"
           "            _new = error_model.correct_pva(_old, x[ins_block])\n"
           "            _J = np.eye(n_states)\n"
           "            _J[np.ix_(error_model.DV, error_model.PHI)] = util.skew_matrix(\n"
           "                _old[VEL_COLS].to_numpy(dtype=float) - _new[VEL_COLS].to_numpy(dtype=float))\n"
           "            P = _J @ P @ _J.T\n"
           "            integrator.set_pva(_new)\n")
    if old not in src:
        raise SystemExit("pyins's run_feedback_filter is not the version this patch knows (1.0.1)")
    ns = dict(vars(filters))
    exec(src.replace(old, new), ns)
    return ns["run_feedback_filter"]


def start(case, nav0, tr0):
    s = nav0.copy()
    err = nav0[VEL] - tr0[VEL]
    if case == "b":
        s[VEL] = tr0[VEL].to_numpy()
    elif case == "c":
        s[VEL] = (tr0[VEL] - err).to_numpy()
    elif case == "e":
        s["yaw_deg"] = tr0["yaw_deg"] - wrap(nav0["yaw_deg"] - tr0["yaw_deg"])
    elif case == "f":
        s[VEL] = tr0[VEL].to_numpy()
        s["vel_n_m_s"] = nav0["vel_n_m_s"]
    elif case == "g":
        s[VEL] = tr0[VEL].to_numpy()
        s["vel_e_m_s"] = nav0["vel_e_m_s"]
    return s


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", nargs="+")
    p.add_argument("--until", type=float, default=40.0, help="seconds of the run to use")
    p.add_argument("--cases", default="abcdefgh")
    a = p.parse_args()
    print(f"{'run':<24} {'case':<4} {'dv0 N/E/D m/s':>22} {'yaw err 0 s':>11} {'step at 1 s':>11} "
          f"{'at 10 s':>8} {'at 30 s':>8} (heading error, deg)")
    for run in a.runs:
        truth = pd.read_csv(f"{run}/truth.csv")
        nav0 = pd.read_csv(f"{run}/nav_aided.csv").iloc[0]
        tr0 = truth.iloc[0]
        imu = pd.read_csv(f"{run}/imu_clean.csv")
        gnss = pd.read_csv(f"{run}/gnss.csv")
        for case in a.cases:
            with tempfile.TemporaryDirectory() as d:
                imu[imu["time_s"] <= a.until + 1e-9].to_csv(f"{d}/imu_clean.csv", index=False)
                gnss[gnss["valid_time_s"] <= a.until + 1e-9].to_csv(f"{d}/gnss.csv", index=False)
                s = start(case, nav0, tr0)
                s.to_frame().T.to_csv(f"{d}/nav_aided.csv", index=False)
                argv = [d] + (["--position-only"] if case == "d" else [])
                original = pyins_anchor.filters.run_feedback_filter
                if case == "h":
                    pyins_anchor.filters.run_feedback_filter = reexpressing_filter()
                try:
                    with contextlib.redirect_stdout(io.StringIO()):
                        pyins_anchor.main(argv)
                finally:
                    pyins_anchor.filters.run_feedback_filter = original
                out = pd.read_csv(f"{d}/pyins_nav.csv")
            m = out.merge(truth[["time_s", "yaw_deg"]], on="time_s", suffixes=("", "_true"))
            e = wrap(m["yaw_deg"] - m["yaw_deg_true"]).to_numpy()
            t = m["time_s"].to_numpy()

            def at(x):
                return e[abs(t - x).argmin()]

            # The update of the fix valid at 1 s lands between the samples of 0.99 s and 1.0 s.
            step = at(1.0) - at(0.99)
            dv = s[VEL].to_numpy(dtype=float) - tr0[VEL].to_numpy(dtype=float)
            print(f"{os.path.basename(run.rstrip('/')):<24} {case:<4} "
                  f"{dv[0]:+7.3f}/{dv[1]:+7.3f}/{dv[2]:+7.3f} {at(0.0):+11.3f} {step:+11.4f} "
                  f"{at(10.0):+8.3f} {at(30.0):+8.3f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
