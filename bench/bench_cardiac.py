"""Benchmark: the cardiac core pipeline (wall parameters of thesis 4.2 on the phantom, then
the wall meshes of every phase and the bull's-eye) against a straightforward per-point
Python loop for the same thickness computation (nearest points by scanning every segment,
the same centerline iterations and normal crossings), timed in the same run.

    python bench/bench_cardiac.py [--phases 30] [--slices 16] [--points 256] [--no-write-md]
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from measure import ROOT, replace_section  # noqa: E402


def loop_thickness(epi, endo, iterations):
    """Per-point Python: the centerline means by scanning every segment, then each normal's
    crossings with every edge. Same algorithm as core, no vectorisation, no spline (linear
    resampling of the means), so it is a lower bound on a naive implementation's time."""
    def nearest(p, poly):
        best, bd = None, math.inf
        n = len(poly)
        for i in range(n):
            ax, ay = poly[i]
            bx, by = poly[(i + 1) % n]
            ex, ey = bx - ax, by - ay
            t = max(0.0, min(1.0, ((p[0] - ax) * ex + (p[1] - ay) * ey) / (ex * ex + ey * ey)))
            cx, cy = ax + t * ex, ay + t * ey
            d = (p[0] - cx) ** 2 + (p[1] - cy) ** 2
            if d < bd:
                best, bd = (cx, cy), d
        return best
    c1, c2 = [tuple(p) for p in epi], [tuple(p) for p in endo]
    for _ in range(iterations):
        m1 = [((a[0] + b[0]) / 2, (a[1] + b[1]) / 2) for a in c1 for b in [nearest(a, c2)]]
        m2 = [((a[0] + b[0]) / 2, (a[1] + b[1]) / 2) for a in c2 for b in [nearest(a, c1)]]
        c1, c2 = m1, m2
    line = [((a[0] + b[0]) / 2, (a[1] + b[1]) / 2) for a, b in zip(c1, c2)]
    out = []
    n = len(line)
    for i, p in enumerate(line):
        tx = line[(i + 1) % n][0] - line[i - 1][0]
        ty = line[(i + 1) % n][1] - line[i - 1][1]
        ln = math.hypot(tx, ty)
        nx, ny = ty / ln, -tx / ln
        hits = []
        for poly, sign in ((epi, 1), (endo, -1)):
            best = math.inf
            for j in range(len(poly)):
                ax, ay = poly[j]
                bx, by = poly[(j + 1) % len(poly)]
                ex, ey = bx - ax, by - ay
                den = nx * ey - ny * ex
                if den == 0:
                    continue
                rx, ry = ax - p[0], ay - p[1]
                s = (rx * ey - ry * ex) / den
                u = (rx * ny - ry * nx) / den
                if 0 <= u <= 1 and s * sign > 0 and abs(s) < best:
                    best = abs(s)
            hits.append(best)
        out.append(hits[0] + hits[1])
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--phases", type=int, default=30)
    ap.add_argument("--slices", type=int, default=16)
    ap.add_argument("--points", type=int, default=256)
    ap.add_argument("--loop-pairs", type=int, default=4, help="contour pairs timed with the loop")
    ap.add_argument("--no-write-md", action="store_true")
    args = ap.parse_args()
    from volumina.core.cardiac import contours as C
    from volumina.core.cardiac import parameters as W
    from volumina.core.cardiac.geometry import bullseye_mesh, wall_mesh
    from volumina.core.cardiac.phantom import PhantomSpec, lv_phantom
    study, _ = lv_phantom(PhantomSpec(phases=args.phases, slices=args.slices, points=args.points))
    pairs = args.phases * args.slices
    W.wall_parameters(lv_phantom(PhantomSpec(phases=2, slices=2, points=64))[0], points=64)  # warm-up
    t = time.perf_counter()
    p = W.wall_parameters(study, points=args.points)
    t_params = time.perf_counter() - t
    t = time.perf_counter()
    meshes = [wall_mesh(p.epi_points[0, ph]) for ph in range(args.phases)]
    meshes += [wall_mesh(p.endo_points[0, ph]) for ph in range(args.phases)]
    bullseye_mesh(args.slices, args.points)
    t_geom = time.perf_counter() - t
    total = t_params + t_geom
    # the loop on a few pairs, scaled to all of them
    t = time.perf_counter()
    for i in range(args.loop_pairs):
        ph, s = divmod(i, args.slices)
        centre = study.endo[0][ph][s].mean(axis=0)
        epi = C.resample(study.epi[0][ph][s], args.points, centre)
        endo = C.resample(study.endo[0][ph][s], args.points, centre)
        loop_thickness(epi, endo, 3)
    t_loop = (time.perf_counter() - t) / args.loop_pairs * pairs
    del meshes
    body = "\n".join([
        f"LV phantom {args.phases} phases x {args.slices} slices x {args.points} points per contour "
        f"({pairs} contour pairs), {os.cpu_count()} cores. One run.", "",
        "| step | time |", "|---|---|",
        f"| wall parameters (thickness both methods, thickening, moment of max. thickness, speed) | {t_params:.2f} s |",
        f"| wall meshes (epi + endo, every phase) and bull's-eye | {t_geom:.3f} s |",
        f"| whole core pipeline | {total:.2f} s |",
        f"| per-point Python loop, thickness only (timed on {args.loop_pairs} pairs, scaled) | {t_loop:.1f} s |",
        f"| speed-up of the pipeline over the loop | {t_loop / total:.0f}x |"])
    print(body)
    if not args.no_write_md:
        replace_section(os.path.join(ROOT, "BENCHMARKS.md"), "Cardiac pipeline", body)


if __name__ == "__main__":
    main()
