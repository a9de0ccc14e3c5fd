#!/usr/bin/env python3
"""Regenerates the replay inputs in this folder from gyro-sim (fixed seeds).

The inputs are checked in, so the replay tests do not depend on the simulator
staying the same; run this only to make new fixtures, then regenerate the
expected outputs (see README.md).

    tests/replay/make_fixtures.py build/tools/gyro-sim
"""
import csv
import io
import math
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def sim(gyro_sim, *args):
    out = subprocess.run([gyro_sim, *args, "-o", "-"], check=True, capture_output=True, text=True).stdout
    return list(csv.DictReader(io.StringIO(out)))


def g(v):
    return f"{float(v):.7g}"


def still_move_still(gyro_sim):
    rows = sim(gyro_sim, "--scenario", "still:3+rotate:1.5:0.8:xy+still:3.5", "--seconds", "8",
               "--rate", "100", "--seed", "21", "--device", "replay")
    with open(HERE / "still-move-still.csv", "w") as f:
        f.write("t_s,gyro_x (rad/s),gyro_y (rad/s),gyro_z (rad/s),"
                "accel_x (m/s^2),accel_y (m/s^2),accel_z (m/s^2),temp (degC)\n")
        for r in rows:
            f.write(",".join([r["t_s"]] + [g(r[k]) for k in list(r)[1:8]]) + "\n")


def xsens_quirks(gyro_sim):
    # An Xsens DOT export: deg/s, orientation columns, a trailing comma, an
    # all-zero first row, a row of NaN and Infinity, and a cut-off row.
    rows = sim(gyro_sim, "--scenario", "boot-still", "--seconds", "5", "--rate", "120", "--seed", "22",
               "--device", "dot", "--sim", "spread=0.02")
    deg = 180.0 / math.pi
    keys = list(rows[0])
    with open(HERE / "xsens-quirks.csv", "w") as f:
        f.write("Time,phi,theta,psi,f_x,f_y,f_z,w_x,w_y,w_z,\n")
        f.write("0,0,0,0,0,0,0,0,0,0,\n")
        for i, r in enumerate(rows[1:], start=1):
            if i == 200:
                f.write(f"{float(r['t_s']):.6f},0.1,0.2,0.3,NaN,0,9.8,Infinity,0,0,\n")
                continue
            if i == 350:
                f.write(f"{float(r['t_s']):.6f},0.1,0.2\n")
                continue
            acc = [g(r[k]) for k in keys[4:7]]
            gyr = [g(float(r[k]) * deg) for k in keys[1:4]]
            f.write(",".join([f"{float(r['t_s']):.6f}", "0.1", "0.2", "0.3"] + acc + gyr) + ",\n")


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    still_move_still(sys.argv[1])
    xsens_quirks(sys.argv[1])
