"""Acceptance of an FTC law against the issue's figures on a set of rows (oracle or given
alpha_hat). Prints one line per (row, alpha) and the misses."""
from __future__ import annotations

import controller_study as cs


def check(rows, design, make_schedule, alphas=(0.7, 0.5, 0.3), config="paper",
          verbose=True, **ftc_kw):
    misses = []
    table = []
    for row in rows:
        h = cs.simulate(dict(row, alpha=1.0), ("lpv", "nominal"), design, config=config)
        hf = cs.simulate(dict(row, alpha=1.0), ("lpv", "ftc"), design, config=config,
                         schedule=make_schedule(), **ftc_kw)
        jh, jhf = cs.J(h, row), cs.J(hf, row)
        tag = (f"{row['road']}{row.get('cls', '')}{row['speed']}/"
               f"{row.get('height', row.get('seed'))}")
        if abs(jhf - jh) > 0.01 * jh:
            misses.append((tag, 1.0, "healthy", jhf, jh))
        line = [f"{tag:12s} healthy nom {jh:.3f} ftc {jhf:.3f}"]
        for a in alphas:
            r = dict(row, alpha=a)
            n = cs.simulate(r, ("lpv", "nominal"), design, config=config)
            f = cs.simulate(r, ("lpv", "ftc"), design, config=config, schedule=make_schedule(),
                            **ftc_kw)
            jn, jf = cs.J(n, r), cs.J(f, r)
            flags = []
            if jf > 1.005 * jn:
                flags.append("HARM")
            if jn > 1.02 * jh and jf > 0.5 * (jn + jh):
                flags.append("NOREC")
            if f["peak_zdef"] > n["peak_zdef"] * (1 + 1e-9):
                flags.append("ZDEF")
            if (row["road"] == "bump" and row["speed"] == 30 and a == 0.5
                    and f["peak_zs"] >= n["peak_zs"]):
                flags.append("PAPERZS")
            for fl in flags:
                misses.append((tag, a, fl, jf, jn))
            table.append((tag, a, jh, jn, jf))
            line.append(f"a{a}: {jn:.3f}/{jf:.3f} k{f['kappa_mean']:.2f} {'+'.join(flags)}")
        if verbose:
            print(" | ".join(line), flush=True)
    return misses, table
