"""The stability suite, one line per case: max value, NaN/Inf count, error against the float64
reference, and the fp24 and fp16 renders' difference from fp32.

    python bench/stability.py [--quick] [--device cpu]

Exits non-zero if any case puts a NaN or an Inf into an image. --quick skips the reference.
"""

from __future__ import annotations

import argparse
import sys

from _common import Table

from fogvol.stability import cases, run_case


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="no reference comparison")
    ap.add_argument("--device", default="cpu")
    args = ap.parse_args()
    bad = 0
    out = Table(["case", "max value", "NaN/Inf", "vs reference", "fp24 vs fp32", "fp16 vs fp32"],
                widths=[58, 10, 7, 12, 12, 12])
    for case in cases():
        r = run_case(case, args.device, reference=not args.quick)
        bad += r.non_finite
        out.row(r.name, f"{r.max_value:.3e}", r.non_finite,
                "-" if r.error_vs_reference is None else f"{r.error_vs_reference:.2e}",
                f"{r.fp24_vs_fp32:.2e}", f"{r.fp16_vs_fp32:.2e}")
    if bad:
        print(f"FAIL: {bad} non-finite pixels")
        sys.exit(1)
    print("no NaN or Inf in any image, in any precision")


if __name__ == "__main__":
    main()
