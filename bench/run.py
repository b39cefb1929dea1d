"""Benchmarks: each figure is a ratio against a reference run in the same process.

    python3 bench/run.py            # all sections
    python3 bench/run.py rigidity   # one section

Sections:
  rigidity  lowering + the pebble game on chains of N bodies, against the rank of the numeric
            rigidity matrix at a random pose (numpy SVD: the "just compute it" reference)
  fourbar   the four-bar example through plan + runtime, against a hand-written numpy closed
            form (the near-limit reference) and a whole-system Newton per sample (scipy,
            warm-started: the "solve everything at once" approach)
  jansen    Jansen's leg, likewise
  designs   many four-bar designs x 360 samples through the batched API, against numpy
  triad     the class-III triad (one numeric block), against the whole-system Newton
  planetary the planetary example (sun fixed, carrier driven, ring free), against numpy
  chain     a chain of N dyads compiled, planned and run for 360 samples: the cost per body
            as N grows (it should stay about flat: linear growth)
  pylinkage the four-bar and Jansen's leg in pylinkage (its numba `step_fast`), when it is
            installed: `pip install -e '.[bench]'`
  animate   `mechc animate`'s renderer (artists made once and moved, blitted on the Agg
            canvas) against the naive matplotlib FuncAnimation that clears the axes and plots
            every frame again, saved with matplotlib's PillowWriter: the four-bar, 360 frames
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def _best(fn, repeat: int = 3) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def chain_source(n: int) -> str:
    """A crank followed by n-1 dyads: each new joint hangs from the last one and a ground pivot."""
    lines = ["mechanism chain {", "    ground O0 = (0, 0)", "    joint  J0 = (0, 20)",
             "    link l0 = [O0, J0]"]
    for i in range(1, n):
        lines += [f"    ground O{i} = (J{i - 1}.x + 40, 0)",
                  f"    joint  J{i} = intersect(circle(J{i - 1}, 70), circle(O{i}, 50), left)",
                  f"    link c{i} = [J{i - 1}, J{i}]", f"    link r{i} = [O{i}, J{i}]"]
    lines += ["    drive m rotary at O0 from ground to J0 "
              "{ angle = initial + 3 deg * sin(360 deg/s * t) }", "}"]
    return "\n".join(lines) + "\n"


def numeric_rank_dof(graph) -> int:
    """DOF from the rank of the rigidity matrix at a random pose (generic with probability 1)."""
    import numpy as np

    rng = np.random.default_rng(0)
    n = len(graph.vertices)
    pos = rng.standard_normal((n, 2))
    rows = np.zeros((len(graph.edges), 2 * n))
    for k, e in enumerate(graph.edges):
        d = pos[e.u] - pos[e.v]
        rows[k, 2 * e.u:2 * e.u + 2] = d
        rows[k, 2 * e.v:2 * e.v + 2] = -d
    sv = np.linalg.svd(rows, compute_uv=False)
    return 2 * n - int((sv > 1e-9 * sv.max()).sum()) - 3


def bench_rigidity() -> list[tuple]:
    from mechc.compiler import compile_text
    from mechc.compiler.diagnostics import Diagnostics
    from mechc.compiler.lower import lower
    from mechc.compiler.rigidity import analyze_rigidity

    rows = []
    for n in (10, 100, 300, 1000):
        model = compile_text(chain_source(n)).models[0]

        def ours():
            g = lower(model)
            return analyze_rigidity(model, g, Diagnostics())

        graph = lower(model)
        t_ours = _best(ours)
        t_ref = _best(lambda: numeric_rank_dof(graph), repeat=1 if n >= 300 else 3)
        # with its drive nothing may be left to move; the numeric rank loses this on long
        # chains (tiny singular values), which is why the combinatorial count is used
        assert ours().dof == 0, n
        agrees = "yes" if numeric_rank_dof(graph) == 0 else "no (ill-conditioned)"
        rows.append((f"chain of {n} dyads ({len(model.bodies) - 1} links)",
                     f"{t_ours * 1e3:.1f} ms",
                     f"{t_ref * 1e3:.1f} ms", f"{t_ref / t_ours:.1f}x", agrees))
    return rows


EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _mechanism(name: str):
    import mechc

    return mechc.load(EXAMPLES / f"{name}.mech")


def _scipy_rate(model, samples: int) -> float:
    """Samples per second of the whole-system Newton (the reference solver of the tests, which
    solves every equation at once per sample with scipy, warm-started)."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    from reference_solver import solve_reference

    from mechc.simulate import sample_times

    t = sample_times(samples, 1.0)
    dt = _best(lambda: solve_reference(model, t), repeat=1)
    return samples / dt


def numpy_fourbar(t, r2=20.0, r3=70.0, r4=50.0, d=60.0, th0=np.pi / 2, w=2 * np.pi):
    """The four-bar in closed form with numpy: crank pin, rocker pin, coupler point."""
    th = th0 + w * t
    ax, ay = r2 * np.cos(th), r2 * np.sin(th)
    dx, dy = d - ax, -ay
    L = np.hypot(dx, dy)
    a = (r3 * r3 - r4 * r4 + L * L) / (2 * L)
    h = np.sqrt(r3 * r3 - a * a)
    ex, ey = dx / L, dy / L
    bx, by = ax + a * ex - h * ey, ay + a * ey + h * ex
    # coupler point at fixed local coordinates (u, v) in the frame A -> B
    u, v = 12.0, 25.0
    cx, cy = (bx - ax) / r3, (by - ay) / r3
    return ax, ay, bx, by, ax + u * cx - v * cy, ay + u * cy + v * cx


def _rate_rows(label: str, mech, reference, fsolve_samples: int) -> list[tuple]:
    """Samples per second of plan + runtime against ``reference(t)`` and the whole-system
    Newton, at 360, 36 000 and 360 000 samples."""
    from mechc.runtime.execute import run_plan
    from mechc.simulate import sample_times

    plan = mech.plan
    fs = _scipy_rate(mech.model, fsolve_samples)
    rows = []
    for n in (360, 36_000, 360_000):
        t = sample_times(n, 1.0)
        ours = n / _best(lambda: run_plan(plan, t))
        ref = n / _best(lambda: reference(t))
        rows.append((f"{label}, {n:,} samples", f"{ours / 1e6:.2f} M/s",
                     f"numpy {ref / 1e6:.2f} M/s", f"{ours / ref:.2f}x numpy",
                     f"{ours / fs:,.0f}x scipy"))
    return rows


def bench_fourbar() -> list[tuple]:
    return _rate_rows("four-bar", _mechanism("fourbar"), numpy_fourbar, 360)


def numpy_jansen(t, w=-2 * np.pi):
    """Jansen's leg in closed form with numpy (the holy numbers, the example's branches)."""
    a, b, c, d, e, f, g, h, i, j, k, l, m = (38, 41.5, 39.3, 40.1, 55.8, 39.4, 36.7, 65.7, 49,
                                             50, 61.9, 7.8, 15)

    def cc(p, r1, q, r2, left):
        dx, dy = q[0] - p[0], q[1] - p[1]
        L = np.hypot(dx, dy)
        aa = (r1 * r1 - r2 * r2 + L * L) / (2 * L)
        hh = np.sqrt(r1 * r1 - aa * aa) * (1 if left else -1)
        ex, ey = dx / L, dy / L
        return (p[0] + aa * ex - hh * ey, p[1] + aa * ey + hh * ex)

    th = np.pi / 2 + w * t
    X = (m * np.cos(th), m * np.sin(th))
    Z = (-a, -l)
    T = cc(X, j, Z, b, False)
    W = cc(Z, d, T, e, True)
    M = cc(X, k, Z, c, True)
    N = cc(W, f, M, g, False)
    F = cc(N, h, M, i, False)
    return X, T, W, M, N, F


def bench_jansen() -> list[tuple]:
    return _rate_rows("Jansen's leg", _mechanism("jansen_leg"), numpy_jansen, 180)


def bench_designs() -> list[tuple]:
    import mechc

    mech = mechc.loads(DESIGN_SOURCE)
    rows = []
    rng = np.random.default_rng(1)
    for D in (1000, 10_000):
        cr = rng.uniform(15, 25, D)
        co = rng.uniform(65, 75, D)
        ro = rng.uniform(45, 55, D)
        ours = D * 360 / _best(lambda: mech.simulate(
            steps=360, params={"crank": cr, "coupler": co, "rocker": ro}, allow_partial=True))
        t = np.arange(360) / 360
        ref = D * 360 / _best(lambda: numpy_fourbar(t[None, :], cr[:, None], co[:, None],
                                                    ro[:, None]))
        rows.append((f"{D:,} four-bar designs x 360", f"{ours / 1e6:.3f} M/s",
                     f"numpy {ref / 1e6:.2f} M/s", f"{ours / ref:.3f}x numpy", ""))
    return rows


DESIGN_SOURCE = """
param crank = 20 mm
param coupler = 70 mm
param rocker = 50 mm
mechanism f {
    ground O2 = (0, 0); ground O4 = (60, 0)
    joint A = polar(crank, 90 deg)
    joint B = intersect(circle(A, coupler), circle(O4, rocker), left)
    link l1 = [O2, A]; link l2 = [A, B]; link l3 = [O4, B]
    drive d rotary at O2 from ground to A { speed 60 rpm }
}"""


def bench_triad() -> list[tuple]:
    from mechc.runtime.execute import run_plan
    from mechc.simulate import sample_times

    mech = _mechanism("class3_triad")
    fs = _scipy_rate(mech.model, 90)
    rows = []
    for n in (360, 3600):
        t = sample_times(n, 1.0)
        ours = n / _best(lambda: run_plan(mech.plan, t), repeat=1)
        rows.append((f"class-III triad, {n:,} samples", f"{ours / 1e3:.1f} k/s",
                     f"scipy {fs / 1e3:.2f} k/s", f"{ours / fs:.1f}x scipy", ""))
    return rows


def numpy_planetary(t, w=np.pi):
    """examples/planetary.mech in closed form: r_sun 20, r_planet 10, r_ring 40, carrier 30 rpm;
    the planet turns (1 + 20/10) times the arm, the ring (1 + 20/40) times."""
    arm = w * t
    ax, ay = 30 * np.cos(arm), 30 * np.sin(arm)
    planet = 3.0 * arm
    mx, my = ax - 8 * np.sin(planet), ay + 8 * np.cos(planet)
    ring = 1.5 * arm
    rx, ry = -45 * np.sin(ring), 45 * np.cos(ring)
    return ax, ay, mx, my, rx, ry


def bench_planetary() -> list[tuple]:
    from mechc.runtime.execute import run_plan
    from mechc.simulate import sample_times

    mech = _mechanism("planetary")
    rows = []
    for n in (3600, 360_000):
        t = sample_times(n, 2.0)
        ours = n / _best(lambda: run_plan(mech.plan, t))
        ref = n / _best(lambda: numpy_planetary(t))
        rows.append((f"planetary, {n:,} samples", f"{ours / 1e6:.2f} M/s",
                     f"numpy {ref / 1e6:.2f} M/s", f"{ours / ref:.2f}x numpy", ""))
    return rows


def numpy_sun_driven(t, w=3 * np.pi):
    """std/planetary.mech `fixed_ring` in closed form: sun 40, planet 20, ring 80 teeth, module
    1 (radii 20, 10, 40), the sun driven at 90 rpm: the carrier turns 20/(20 + 40) of the sun,
    the planet (relative to the sketch) the carrier's angle less 2x the sun's turn past it."""
    sun = w * t
    arm = sun * 20 / 60
    ax, ay = 30 * np.cos(arm), 30 * np.sin(arm)
    planet = arm - 2.0 * (sun - arm)
    mx, my = ax - 5 * np.sin(planet), ay + 5 * np.cos(planet)
    sx, sy = -10 * np.sin(sun), 10 * np.cos(sun)
    return ax, ay, mx, my, sx, sy


def numpy_yoke(t, w=2 * np.pi):
    """std/scotch_yoke.mech in closed form: crank 20 from 90 deg, the yoke 10 to the right of
    the pin on the guide at height 40, its slot ends 30 below and above the pin's height 0."""
    a = np.pi / 2 + w * t
    ax, ay = 20 * np.cos(a), 20 * np.sin(a)
    yx = ax + 10
    return ax, ay, yx, ax, ax


def bench_closed() -> list[tuple]:
    """Trains and yokes that were numeric blocks before the EPICYCLIC and LINE_LINE steps."""
    import mechc
    from mechc.runtime.execute import run_plan
    from mechc.simulate import sample_times

    std = Path(__file__).resolve().parents[1] / "stdlib"
    rows = []
    for label, path, name, ref in (
            ("sun-driven planetary (ring fixed)", "planetary.mech", "fixed_ring",
             numpy_sun_driven),
            ("Scotch yoke", "scotch_yoke.mech", "scotch_yoke", numpy_yoke)):
        mech = mechc.load(std / path, mechanism=name)
        kinds = ", ".join(s.kind.value for s in mech.plan.steps)
        n = 360_000
        t = sample_times(n, 1.0)
        ours = n / _best(lambda: run_plan(mech.plan, t))
        theirs = n / _best(lambda: ref(t))
        rows.append((f"{label}, {n:,} samples ({kinds})", f"{ours / 1e6:.2f} M/s",
                     f"numpy {theirs / 1e6:.2f} M/s", f"{ours / theirs:.2f}x numpy", ""))
    return rows


def bench_chain() -> list[tuple]:
    from mechc.compiler import compile_text
    from mechc.compiler.plan import compile_plan
    from mechc.runtime.execute import run_plan
    from mechc.simulate import sample_times

    rows = []
    base = None
    t = sample_times(360, 1.0)
    for n in (100, 300, 1000):
        src = chain_source(n)
        t0 = time.perf_counter()
        model = compile_text(src).models[0]
        t1 = time.perf_counter()
        plan = compile_plan(model)
        t2 = time.perf_counter()
        out = run_plan(plan, t)
        t3 = time.perf_counter()
        assert out.valid.all()
        per_body = (t3 - t0) / (len(model.bodies) - 1)
        base = base or per_body
        rows.append((f"chain of {n} dyads ({len(model.bodies) - 1} links)",
                     f"{(t3 - t0):.2f} s in all", f"check {t1 - t0:.2f} s, plan {t2 - t1:.2f} s,"
                     f" run {t3 - t2:.3f} s", f"{per_body * 1e3:.2f} ms per link",
                     f"{per_body / base:.2f}x the 100-dyad cost per link"))
    return rows


def _pylinkage_models():
    """The four-bar and Jansen's leg of examples/ built in pylinkage (same dimensions and
    branches, the crank turning one degree per step)."""
    import pylinkage as pl

    step = 2 * np.pi / 360
    O2, O4 = pl.Ground(0, 0), pl.Ground(60, 0)
    A = pl.Crank(O2, 20, angular_velocity=step, initial_angle=np.pi / 2)
    B = pl.RRRDyad(A, O4, 70, 50, x=63.3, y=49.9)
    fourbar = pl.Linkage([O2, O4, A, B])
    a, b, c, d, e, f, g, h, i, j, k, l, m = (38, 41.5, 39.3, 40.1, 55.8, 39.4, 36.7, 65.7, 49,
                                             50, 61.9, 7.8, 15)
    # the sketch of examples/jansen_leg.mech, as first guesses for each joint's branch
    mech = _mechanism("jansen_leg")
    pos = {p.name: (p.x, p.y) for p in mech.model.points}
    O, Z = pl.Ground(0, 0), pl.Ground(-a, -l)
    X = pl.Crank(O, m, angular_velocity=-step, initial_angle=np.pi / 2)
    T = pl.RRRDyad(X, Z, j, b, *pos["T"])
    W = pl.RRRDyad(Z, T, d, e, *pos["W"])
    M = pl.RRRDyad(X, Z, k, c, *pos["M"])
    N = pl.RRRDyad(W, M, f, g, *pos["N"])
    F = pl.RRRDyad(N, M, h, i, *pos["F"])
    jansen = pl.Linkage([O, Z, X, T, W, M, N, F])
    return {"four-bar": (fourbar, _mechanism("fourbar")), "Jansen's leg": (jansen, mech)}


def bench_pylinkage() -> list[tuple]:
    try:
        import pylinkage  # noqa: F401
    except ImportError:
        return [("pylinkage is not installed", "", "", "", "")]
    from mechc.runtime.execute import run_plan
    from mechc.simulate import sample_times

    rows = []
    n = 360_000
    for label, (linkage, mech) in _pylinkage_models().items():
        linkage.step_fast(iterations=360)  # compile once, outside the timing
        ref = n / _best(lambda: linkage.step_fast(iterations=n), repeat=1)
        t = sample_times(n, 1.0)
        ours = n / _best(lambda: run_plan(mech.plan, t))
        rows.append((f"{label}, {n:,} samples", f"{ours / 1e6:.2f} M/s",
                     f"pylinkage {ref / 1e6:.3f} M/s", f"{ours / ref:.1f}x pylinkage", ""))
    return rows


def naive_animation(res, size=(640, 480), dpi=100.0):
    """The obvious matplotlib animation of a Result: every frame clears the axes and plots the
    links, the joints, the trace and the time again (what `runtime/draw/` avoids)."""
    from matplotlib.animation import FuncAnimation
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(size[0] / dpi, size[1] / dpi), dpi=dpi)
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0, 0, 1, 1))
    P = res.P
    links = [b["points"] for b in res.metadata["bodies"][1:]]
    traced = res.metadata["traced"]
    lo, hi = np.nanmin(P.reshape(-1, 2), axis=0), np.nanmax(P.reshape(-1, 2), axis=0)
    pad = 0.1 * (hi - lo).max()

    def draw(s):
        ax.clear()
        ax.set_axis_off()
        ax.set_aspect("equal")
        ax.set_xlim(lo[0] - pad, hi[0] + pad)
        ax.set_ylim(lo[1] - pad, hi[1] + pad)
        for pts in links:
            xy = P[s, pts + pts[:1]] if len(pts) > 2 else P[s, pts]
            ax.plot(xy[:, 0], xy[:, 1], lw=5, solid_capstyle="round")
        ax.plot(P[s, :, 0], P[s, :, 1], "o", mfc="white", mec="k")
        for i in traced:
            ax.plot(P[:s + 1, i, 0], P[:s + 1, i, 1], lw=1.5)
        ax.text(0.01, 0.98, f"t = {res.times[s]:.3f} s", transform=ax.transAxes, va="top")
    return FuncAnimation(fig, draw, frames=range(P.shape[0]), cache_frame_data=False)


def bench_animate() -> list[tuple]:
    import tempfile

    from matplotlib.animation import PillowWriter

    from mechc.runtime import draw as anim

    res = _mechanism("fourbar").simulate()  # 360 samples: 360 frames
    n = res.P.shape[0]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        scene = anim.Scene(res)
        idx = anim.frame_indices(n)
        t_draw = _best(lambda: sum(1 for _ in scene.frames(idx)))
        naive = naive_animation(res)

        def naive_draw():
            for s in range(n):
                naive._func(s)
                naive._fig.canvas.draw()
        t_naive_draw = _best(naive_draw, repeat=1)
        rows.append((f"four-bar, {n} frames drawn (640x480)", f"{t_draw:.2f} s",
                     f"naive {t_naive_draw:.2f} s", f"{t_naive_draw / t_draw:.1f}x naive",
                     f"{n / t_draw:.0f} frames/s"))
        t_gif = _best(lambda: anim.write_animation(res, out / "a.gif"))
        t_naive_gif = _best(lambda: naive_animation(res).save(out / "n.gif",
                                                              writer=PillowWriter(fps=30)),
                            repeat=1)
        rows.append((f"four-bar, {n} frames as a GIF", f"{t_gif:.2f} s",
                     f"naive {t_naive_gif:.2f} s", f"{t_naive_gif / t_gif:.1f}x naive",
                     f"{(out / 'a.gif').stat().st_size / 1e6:.1f} MB"))
        t_html = _best(lambda: anim.write_animation(res, out / "a.html"), repeat=1)
        rows.append((f"four-bar, {n} frames as an HTML page", f"{t_html:.2f} s", "", "",
                     f"{(out / 'a.html').stat().st_size / 1e6:.1f} MB"))
        if anim.find_ffmpeg():
            t_mp4 = _best(lambda: anim.write_animation(res, out / "a.mp4"), repeat=1)
            rows.append((f"four-bar, {n} frames as an MP4", f"{t_mp4:.2f} s", "", "",
                         f"{(out / 'a.mp4').stat().st_size / 1e6:.2f} MB"))
        else:
            rows.append(("four-bar as an MP4", "ffmpeg is not installed", "", "", ""))
    return rows


SECTIONS = {"rigidity": ("lowering + rigidity analysis vs numeric rank (SVD)", bench_rigidity),
            "fourbar": ("four-bar: samples per second", bench_fourbar),
            "jansen": ("Jansen's leg: samples per second", bench_jansen),
            "designs": ("batched designs through one plan", bench_designs),
            "triad": ("class-III triad: a numeric block", bench_triad),
            "planetary": ("a planetary train: rolling on unwrapped angles", bench_planetary),
            "closed": ("closed forms for a sun-driven train and a Scotch yoke", bench_closed),
            "chain": ("long chains: compile, plan and run 360 samples", bench_chain),
            "pylinkage": ("pylinkage's step_fast on the same mechanisms", bench_pylinkage),
            "animate": ("rendering animations: artists moved and blitted vs redrawn",
                        bench_animate)}


def main(argv: list[str]) -> int:
    if any(a in ("-h", "--help") for a in argv):
        print(__doc__)
        return 0
    unknown = [a for a in argv if a not in SECTIONS]
    if unknown:
        print(f"unknown section {', '.join(unknown)}; the sections are {', '.join(SECTIONS)}",
              file=sys.stderr)
        return 2
    wanted = argv or list(SECTIONS)
    for key in wanted:
        title, fn = SECTIONS[key]
        rows = fn()
        print(f"\n## {key}: {title}\n")
        head = {"rigidity": ("case", "mechc", "reference", "speed-up", "reference agrees"),
                "chain": ("case", "total", "stages", "per link", "growth"),
                "animate": ("case", "mechc", "reference", "vs reference", "rate / size")}.get(
            key, ("case", "mechc", "reference", "vs reference", "vs whole-system Newton"))
        widths = [max(len(str(r[i])) for r in rows + [head]) for i in range(len(head))]
        print("| " + " | ".join(h.ljust(w) for h, w in zip(head, widths)) + " |")
        print("|" + "|".join("-" * (w + 2) for w in widths) + "|")
        for r in rows:
            print("| " + " | ".join(str(c).ljust(w) for c, w in zip(r, widths)) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
