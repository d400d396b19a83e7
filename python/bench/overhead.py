"""Per-step overhead of the Python path against the Rust one.

Times STEPS steps of the same problem (default: the 2D Sedov blast at
128^2, f32, global time step, 2 threads) through ``simd_sph`` and through
the facade from Rust (python/examples/step_timer.rs, the same
``Sim::problem`` and ``Sim::step`` calls), in alternating runs, and reports
the medians and the overhead. Run from the repository root, in a venv with
simd_sph installed:

    venv/bin/python python/bench/overhead.py [--runs 5] [--steps 20]

It builds the Rust side first (`cargo build --release --example step_timer`
in python/, the same profile and RUSTFLAGS as `pip install ./python`).
"""

import argparse
import os
import statistics
import subprocess
import sys
import time

import simd_sph

HERE = os.path.dirname(os.path.abspath(__file__))
CRATE = os.path.dirname(HERE)


def python_run(args, options):
    sim = simd_sph.problems.problem(args.problem, n=args.n, dim=args.dim,
                                    precision=args.precision, **options)
    for _ in range(args.warmup):
        sim.step()
    start = time.perf_counter()
    for _ in range(args.steps):
        sim.step()
    return time.perf_counter() - start


def rust_run(binary, args, options):
    cmd = [binary, args.problem, str(args.n), str(args.dim), args.precision,
           str(args.warmup), str(args.steps)]
    cmd += [f"{k}={v}" for k, v in options.items()]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True)
    return float(out.stdout.strip())


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--problem", default="sedov")
    parser.add_argument("--n", type=int, default=128)
    parser.add_argument("--dim", type=int, default=2)
    parser.add_argument("--precision", default="f32")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--timestep", default="global")
    parser.add_argument("--warmup", type=int, default=3)
    parser.add_argument("--steps", type=int, default=20)
    parser.add_argument("--runs", type=int, default=5)
    args = parser.parse_args()
    options = {"threads": str(args.threads), "timestep": args.timestep}

    subprocess.run(["cargo", "build", "--quiet", "--release", "--example", "step_timer"],
                   cwd=CRATE, check=True)
    binary = os.path.join(CRATE, "target", "release", "examples", "step_timer")

    py_times, rust_times = [], []
    for run in range(args.runs):
        # Alternate which goes first, so drifts of the machine hit both.
        pair = [("rust", lambda: rust_run(binary, args, options)),
                ("python", lambda: python_run(args, options))]
        if run % 2:
            pair.reverse()
        for name, fn in pair:
            t = fn() / args.steps
            (rust_times if name == "rust" else py_times).append(t)
            print(f"run {run + 1} {name:6s} {1e3 * t:8.3f} ms/step", file=sys.stderr)

    py, rust = statistics.median(py_times), statistics.median(rust_times)
    print(f"{args.problem} {args.n}^{args.dim} {args.precision} timestep={args.timestep} "
          f"threads={args.threads}: {args.steps} steps after {args.warmup}, "
          f"medians of {args.runs} alternating runs")
    print(f"  Rust   (facade, step_timer) {1e3 * rust:8.3f} ms/step")
    print(f"  Python (simd_sph)           {1e3 * py:8.3f} ms/step")
    print(f"  overhead                    {100.0 * (py / rust - 1.0):+8.2f} %")


if __name__ == "__main__":
    main()
