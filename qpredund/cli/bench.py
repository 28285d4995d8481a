"""``qpredund bench``: the benchmarks of :mod:`qpredund.bench`, in one run."""

from __future__ import annotations

import argparse
import os
import sys

HELP = """\
Measure, in one run, with medians and p99 over many repetitions after a warm-up:
  1. the step time of Controller.solve (OSQP, ProxSuite, closed form) on a 7-DoF control loop,
     against qpsolvers.solve_qp by hand and a numpy transcription of Eq. (21);
  2. Pink (pin-pink) on the bundled Panda doing the same job;
  3. scaling with DoF (planar arms of 3, 7, 15, 30, 60 links), every method, a plot;
  4. the round trip through `qpredund serve` (Python and Rust clients) against a bare Zenoh echo,
     and the throughput with 1, 2 and 4 concurrent clients;
     4b (stages). where a round trip's time goes, stage by stage, against the echo;
     4c (control). the Rust client's model-mode control loop alone;
  5. the resident size of a server holding 100 warm client sessions.
Prints markdown tables on stdout; progress (on a terminal only) on stderr. Nothing here fails on a
slow machine: targets are reported as met or missed.

OPENBLAS_CORETYPE / OPENBLAS_L2_SIZE (set on some processors for old OpenBLAS builds) slow a current
numpy down: `make bench` unsets both for this command only; the JSON records the BLAS kernel in use.
"""


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("bench", help="benchmarks: step time, peers, scaling, round trip",
                                   description=HELP,
                                   formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true",
                        help="a reduced run (few repetitions, no Rust client): checks, not figures")
    parser.add_argument("--json", metavar="FILE", help="write every figure and ratio to FILE")
    parser.add_argument("--out", metavar="DIR", help="write the plots (and profiles) into DIR")
    parser.add_argument("--only", metavar="LIST",
                        help="comma-separated sections: steps, pink, scaling, roundtrip, stages, "
                             "control, memory, pointcloud, restarts, harvest")
    parser.add_argument("--profile", action="store_true",
                        help="profile the qpredund side of every missed in-process target "
                             "(cProfile + pyinstrument; text files in --out)")
    parser.add_argument("--no-rust", action="store_true", help="leave the Rust client out")
    parser.add_argument("--build-rust", action="store_true",
                        help="build the Rust client with cargo when no binary is found")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..bench import SECTIONS, report, run as run_bench, write_json

    sections = SECTIONS
    if args.only:
        sections = tuple(s.strip() for s in args.only.split(",") if s.strip())
        unknown = [s for s in sections if s not in SECTIONS]
        if unknown:
            print(f"qpredund bench: --only: unknown section(s) {', '.join(unknown)} "
                  f"(known: {', '.join(SECTIONS)})", file=sys.stderr)
            return 2
    if os.environ.get("OPENBLAS_CORETYPE") and sys.stderr.isatty():
        print("qpredund bench: OPENBLAS_CORETYPE is set; it slows numpy's OpenBLAS down "
              "(`make bench` unsets it for the benchmark)", file=sys.stderr)
    results = run_bench(quick=args.quick, sections=sections, out_dir=args.out,
                        profile=args.profile, rust=not args.no_rust, build_rust=args.build_rust)
    if args.out:
        results["plots"] = report.plots(results, args.out)
    if args.json:
        write_json(results, args.json)
    sys.stdout.write(report.markdown(results))
    if args.json:
        sys.stdout.write(f"\nJSON: {args.json}\n")
    if results.get("plots"):
        sys.stdout.write("Plots: " + ", ".join(results["plots"]) + "\n")
    for key, error in results.get("errors", {}).items():
        print(f"qpredund bench: section {key} failed: {error}\n{results[key]['traceback']}",
              file=sys.stderr)
    return 1 if results.get("errors") else 0
