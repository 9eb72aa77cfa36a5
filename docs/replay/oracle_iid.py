#!/usr/bin/env python3
"""The oracle on a coverage table of the i.i.d. studies (coverage300-*.txt,
coverage96-*.txt): for each bag, whether its true phi lies in the 90% interval
of phi given the true drag product D under the default prior (P uniform on
[0.1, 0.74], phi on [15, 50] deg, grain density 2000 kg/m^3: phi given D has
density cot(phi) on the band both bounds allow). That interval is an exact
90% procedure, so its hits on a table measure the chance in the table's
truths; where D is pinned by the data, the twin's P and phi intervals are it.
Usage: docs/replay/oracle_iid.py docs/replay/coverage300-full.txt ...
"""
import math
import re
import sys

RHO = 2000.0


def cdf(d, phi):
    a = max(15.0, math.degrees(math.atan(d / (0.74 * RHO))))
    b = min(50.0, math.degrees(math.atan(d / (0.1 * RHO))))
    ls = lambda x: math.log(math.sin(math.radians(x)))
    return (ls(phi) - ls(a)) / (ls(b) - ls(a))


for f in sys.argv[1:]:
    n = twin = orc = both = below = above = 0
    for line in open(f):
        m = re.match(r"^\s*\d+ P ([\d.]+) phi ([\d.]+) sc\s+[\d.]+ D\s+[\d.]+:", line)
        if not m:
            continue
        p, phi = float(m.group(1)), float(m.group(2))
        u = cdf(math.tan(math.radians(phi)) * p * RHO, phi)
        miss_t = re.findall(r"(!?)\[", line)[1] == "!"
        miss_o = not 0.05 <= u <= 0.95
        n += 1
        twin += miss_t
        orc += miss_o
        both += miss_t and miss_o
        below += u < 0.05
        above += u > 0.95
    print(f"{f}: {n} bags; phi outside: twin {twin}, oracle {orc} "
          f"({below} in the lower 5% tail, {above} in the upper), both {both}; "
          f"coverage twin {1 - twin / n:.3f}, oracle {1 - orc / n:.3f}")
