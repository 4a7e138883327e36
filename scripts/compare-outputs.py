#!/usr/bin/env python3
"""Numerical comparison of two output folders written by scripts/outputs.sh, for a documented
numerical change (where scripts/check-outputs.sh, which wants identical bytes, fails):

    scripts/compare-outputs.py BASE HEAD [--bound 1e-12]

Every file present in one folder must be present in the other. Files with the same bytes are
counted; for the others the text is split into numbers and the rest, the rest must be the
same, and each number is compared:

- CSV columns: the largest |difference| over the column, relative to the scale of the
  column's unit in that file (the largest |value| in BASE of the columns whose names end in
  the same unit, `_m_s2`, `_rad_s`, `_deg`, …: a vector's components share its magnitude;
  latitude and longitude each on their own), so
  that a component near zero does not read as a large change; cells beyond the bound are
  counted (a quantized output steps by a whole quantum where its input crosses a level);
- numbers in JSON, Markdown, HTML, SVG and text: |difference| relative to max(|a|, |b|), and,
  for numbers printed with at most 10 significant digits (a table's, not a float's shortest
  text), also in units of the last printed digit (a value printed with 4 digits may change in
  its last digit when the value moves by 1e-15 across a rounding boundary).

Prints every differing file, and the worst per kind. Exits 1 when anything exceeds its bound,
listing what: a CSV column's change beyond --bound of its unit's scale, a number printed with
at most 10 digits that moves by more than one unit of its last digit, a full-precision number
(JSON, text) that moves by more than --text-bound relative, text around the numbers that
differs (a plot's points, a table's layout), a `.raw` file that differs without a `.csv` twin
to compare, or a file in one folder only. A numerical change that moves derived quantities
(error statistics: differences of nearly equal values, positions of maxima, plots) exits 1
by design: the report says by how much, and the change's note says why that is expected.
"""
import argparse
import csv
import os
import re
import sys

BOUND = 1e-12
NUMBER = re.compile(rb"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")


def files(root):
    out = set()
    for d, _, names in os.walk(root):
        for n in names:
            out.add(os.path.relpath(os.path.join(d, n), root))
    return out


def as_float(s):
    try:
        return float(s)
    except ValueError:
        return None


def compare_csv(a, b):
    """(worst relative-to-scale change, its column, worst absolute change, cells beyond the bound)
    or an error text."""
    ra = list(csv.reader(a.decode().splitlines()))
    rb = list(csv.reader(b.decode().splitlines()))
    if len(ra) != len(rb) or (ra and ra[0] != rb[0]):
        return f"rows or header differ ({len(ra)} vs {len(rb)} lines)"
    header = ra[0] if ra else []
    scale = [0.0] * len(header)
    diff = [0.0] * len(header)
    changes = []
    for line, (x, y) in enumerate(zip(ra[1:], rb[1:]), start=2):
        if len(x) != len(y):
            return f"line {line}: {len(x)} vs {len(y)} cells"
        for i, (p, q) in enumerate(zip(x, y)):
            if i >= len(header):
                return f"line {line}: more cells than the header's {len(header)}"
            if p == q:
                fp = as_float(p)
                if fp is not None:
                    scale[i] = max(scale[i], abs(fp))
                continue
            fp, fq = as_float(p), as_float(q)
            if fp is None or fq is None:
                return f"line {line}, column {header[i]}: {p!r} vs {q!r}"
            scale[i] = max(scale[i], abs(fp))
            diff[i] = max(diff[i], abs(fp - fq))
            changes.append((i, abs(fp - fq)))
    units = [unit(h) for h in header]
    unit_scale = {}
    for u, s in zip(units, scale):
        unit_scale[u] = max(unit_scale.get(u, 0.0), s)
    col_scale = [unit_scale[u] for u in units]
    worst = (0.0, "", 0.0)
    for i, name in enumerate(header):
        rel = diff[i] / col_scale[i] if col_scale[i] > 0 else (0.0 if diff[i] == 0 else float("inf"))
        if rel > worst[0]:
            worst = (rel, name, diff[i])
    beyond = sum(1 for i, d in changes if d > BOUND * col_scale[i])
    return worst + (beyond,)


def unit(name):
    """A column's unit: what follows its quantity's name (`accel_x_m_s2` → `m_s2`)."""
    if name in ("lat_deg", "lon_deg", "lat_rad", "lon_rad"):
        return name  # a position, not an angle of attitude
    for u in ("rad_s2", "rad_s", "deg_s", "deg_h", "m_s2", "m_s", "rad", "deg", "m", "ns", "s", "c"):
        if name.endswith("_" + u):
            return u
    return name


def last_digit(token):
    """One unit of the last printed digit of a number token."""
    t = token.decode().lstrip("+-")
    mant, _, exp = t.lower().partition("e")
    decimals = len(mant.partition(".")[2])
    return 10.0 ** (int(exp or 0) - decimals)


def significant(token):
    """The number of significant digits a number token was printed with."""
    mant = token.decode().lstrip("+-").lower().partition("e")[0].replace(".", "")
    return len(mant.lstrip("0")) or 1


def compare_text(a, b):
    """(worst relative change, worst change in units of the last printed digit) or an error."""
    ta, tb = NUMBER.split(a), NUMBER.split(b)
    na, nb = NUMBER.findall(a), NUMBER.findall(b)
    if ta != tb or len(na) != len(nb):
        return "the text around the numbers differs"
    rel, units, full_rel = 0.0, 0.0, 0.0
    for p, q in zip(na, nb):
        fp, fq = float(p), float(q)
        if fp == fq:
            continue
        r = abs(fp - fq) / max(abs(fp), abs(fq))
        rel = max(rel, r)
        if max(significant(p), significant(q)) <= 10:
            units = max(units, abs(fp - fq) / max(last_digit(p), last_digit(q)))
        else:
            full_rel = max(full_rel, r)
    return rel, units, full_rel


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("base")
    ap.add_argument("head")
    ap.add_argument("--bound", type=float, default=1e-12)
    ap.add_argument("--text-bound", type=float, default=1e-12)
    args = ap.parse_args()
    global BOUND
    BOUND = args.bound
    fa, fb = files(args.base), files(args.head)
    bad = False
    for only, where in ((fa - fb, args.base), (fb - fa, args.head)):
        for f in sorted(only):
            print(f"only in {where}: {f}")
            bad = True
    same = 0
    beyond = []
    csv_worst = (0.0, "", "", 0.0)
    text_worst = (0.0, "")
    units_worst = (0.0, "")
    for f in sorted(fa & fb):
        a = open(os.path.join(args.base, f), "rb").read()
        b = open(os.path.join(args.head, f), "rb").read()
        if a == b:
            same += 1
            continue
        if f.endswith(".raw"):
            twin = f[: -len(".raw")] + ".csv"
            if twin in fa & fb:
                print(f"{f}: binary files differ (compared through {twin})")
            else:
                print(f"{f}: binary files differ, and there is no {twin} to compare them through")
                beyond.append(f)
            continue
        r = compare_csv(a, b) if f.endswith(".csv") else compare_text(a, b)
        if isinstance(r, str):
            print(f"{f}: {r}")
            beyond.append(f)
            continue
        if f.endswith(".csv"):
            more = f"; {r[3]} cells beyond the bound" if r[3] else ""
            print(f"{f}: column {r[1]} changes by {r[2]:.3g}, {r[0]:.3g} of its unit's scale{more}")
            if r[0] > csv_worst[0]:
                csv_worst = (r[0], f, r[1], r[2])
            if r[0] > args.bound:
                beyond.append(f)
        else:
            print(f"{f}: numbers change by {r[0]:.3g} relative, {r[1]:.3g} units of the last printed digit "
                  f"(printed with ≤ 10 digits), {r[2]:.3g} relative (full precision)")
            if r[0] > text_worst[0]:
                text_worst = (r[0], f)
            if r[1] > units_worst[0]:
                units_worst = (r[1], f)
            if r[1] > 1.0 + 1e-9 or r[2] > args.text_bound:
                beyond.append(f)
    print(f"identical: {same} of {len(fa & fb)} files")
    print(f"worst CSV column: {csv_worst[0]:.3g} of its scale ({csv_worst[2]} of {csv_worst[1]}, "
          f"|difference| {csv_worst[3]:.3g}); bound {args.bound:g}")
    print(f"worst printed number: {text_worst[0]:.3g} relative ({text_worst[1]}), "
          f"{units_worst[0]:.3g} units of the last printed digit ({units_worst[1]})")
    if beyond:
        print(f"beyond the bounds: {len(beyond)} files: {', '.join(beyond)}")
    sys.exit(1 if bad or beyond else 0)


if __name__ == "__main__":
    main()
