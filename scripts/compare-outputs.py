#!/usr/bin/env python3
"""Numerical comparison of two output folders written by scripts/outputs.sh, for a documented
numerical change (where scripts/check-outputs.sh, which wants identical bytes, fails):

    scripts/compare-outputs.py BASE HEAD [--bound 1e-12]

Every file present in one folder must be present in the other. Files with the same bytes are
counted; for the others the text is split into numbers and the rest, the rest must be the
same, and each number is compared:

- CSV columns: the largest |difference| over the column, relative to the scale of the
  column's unit in that file (the largest |value| in BASE of the columns whose names end in
  the same unit, `_m_s2`, `_rad_s`, `_deg`, …: a vector's components share its magnitude), so
  that a component near zero does not read as a large change; cells beyond the bound are
  counted (a quantized output steps by a whole quantum where its input crosses a level);
- numbers in JSON, Markdown, HTML, SVG and text: |difference| relative to max(|a|, |b|), and,
  for numbers printed with at most 10 significant digits (a table's, not a float's shortest
  text), also in units of the last printed digit (a value printed with 4 digits may change in
  its last digit when the value moves by 1e-15 across a rounding boundary).

Prints the worst file and column per kind, and exits 1 when a CSV column's relative change
exceeds --bound, when the non-numeric text differs, or when a printed number changes by more
than one unit of its last printed digit.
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
    """(worst relative-to-scale change, its column, worst absolute change) or an error text."""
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
            if p == q:
                fp = as_float(p)
                if fp is not None and i < len(scale):
                    scale[i] = max(scale[i], abs(fp))
                continue
            fp, fq = as_float(p), as_float(q)
            if fp is None or fq is None:
                return f"line {line}, column {header[i] if i < len(header) else i}: {p!r} vs {q!r}"
            scale[i] = max(scale[i], abs(fp))
            diff[i] = max(diff[i], abs(fp - fq))
            changes.append((i, abs(fp - fq)))
    units = [unit(h) for h in header]
    unit_scale = {}
    for u, s in zip(units, scale):
        unit_scale[u] = max(unit_scale.get(u, 0.0), s)
    col_scale = [unit_scale[u] for u in units]
    worst = (0.0, "", 0.0, 0)
    for i, name in enumerate(header):
        rel = diff[i] / col_scale[i] if col_scale[i] > 0 else (0.0 if diff[i] == 0 else float("inf"))
        if rel > worst[0]:
            worst = (rel, name, diff[i], 0)
    beyond = sum(1 for i, d in changes if d > BOUND * col_scale[i])
    return worst[:3] + (beyond,)


def unit(name):
    """A column's unit: what follows its quantity's name (`accel_x_m_s2` → `m_s2`)."""
    for u in ("rad_s2", "rad_s", "m_s2", "m_s", "rad", "deg", "m", "ns", "s", "c"):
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
    rel, units = 0.0, 0.0
    for p, q in zip(na, nb):
        if p == q:
            continue
        fp, fq = float(p), float(q)
        rel = max(rel, abs(fp - fq) / max(abs(fp), abs(fq)))
        if max(significant(p), significant(q)) <= 10:
            units = max(units, abs(fp - fq) / max(last_digit(p), last_digit(q)))
    return rel, units


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("base")
    ap.add_argument("head")
    ap.add_argument("--bound", type=float, default=1e-12)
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
            print(f"{f}: binary files differ (compared through their CSV twins)")
            continue
        if f.endswith(".csv"):
            r = compare_csv(a, b)
            if isinstance(r, str):
                print(f"{f}: {r}")
                bad = True
                continue
            more = f"; {r[3]} cells beyond the bound" if r[3] else ""
            print(f"{f}: column {r[1]} changes by {r[2]:.3g}, {r[0]:.3g} of its unit's scale{more}")
            if r[0] > csv_worst[0]:
                csv_worst = (r[0], f, r[1], r[2])
            bad |= r[0] > args.bound
        else:
            r = compare_text(a, b)
            if isinstance(r, str):
                print(f"{f}: {r}")
                bad = True
                continue
            print(f"{f}: numbers change by {r[0]:.3g} relative, {r[1]:.3g} units of the last printed digit")
            if r[0] > text_worst[0]:
                text_worst = (r[0], f)
            if r[1] > units_worst[0]:
                units_worst = (r[1], f)
            bad |= r[1] > 1.0 + 1e-9
    print(f"identical: {same} of {len(fa & fb)} files")
    print(f"worst CSV column: {csv_worst[0]:.3g} of its scale ({csv_worst[2]} of {csv_worst[1]}, "
          f"|difference| {csv_worst[3]:.3g}); bound {args.bound:g}")
    print(f"worst printed number: {text_worst[0]:.3g} relative ({text_worst[1]}), "
          f"{units_worst[0]:.3g} units of the last printed digit ({units_worst[1]})")
    sys.exit(1 if bad else 0)


if __name__ == "__main__":
    main()
