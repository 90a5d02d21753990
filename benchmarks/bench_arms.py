"""The default ``pinadapt bench`` on the arms whose recommendations the docs give: UR5, Panda
(fingers locked), xArm7 and UR10 as their URDFs are, and xArm7 and UR10 with the drives' rotor
inertia (armature 0.1 kg m², what a real drive adds to a light wrist). Each report and heatmap
goes to ``docs/bench/<arm>[_armature]_report.md`` / ``_heatmap.png`` with the date, the CPU and
the commit; a summary page of the recommendations to ``docs/benchmarks/recommendations.md``.

Run: python benchmarks/bench_arms.py [--quick] [ARM ...]
``--quick``: one seed of 6 s per law and scenario instead of three of 10 s.
"""

from __future__ import annotations

import shutil
import sys
import tempfile
import time
from pathlib import Path

from _report import commit, machine, write_page

from pinadapt.study.bench import bench

ARMS = {
    "ur5": {},
    "panda_arm": {},
    "xarm7": {},
    "ur10": {},
    "xarm7_armature": {"robot": "xarm7", "armature": 0.1},
    "ur10_armature": {"robot": "ur10", "armature": 0.1},
}
DOCS = Path(__file__).resolve().parents[1] / "docs"


def main() -> None:
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    quick = "--quick" in sys.argv
    seeds, T = (1, 6.0) if quick else (3, 10.0)
    rows = []
    for key in args or list(ARMS):
        spec = dict(ARMS[key])
        robot = spec.pop("robot", key)
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            res = bench(robot, seeds=seeds, T=T, out=tmp, progress=True, **spec)
            wall = time.perf_counter() - t0
            stamp = (
                f"*Written by `benchmarks/bench_arms.py{' --quick' if quick else ''}` on "
                f"{time.strftime('%Y-%m-%d')}, {machine()}, commit {commit()}; "
                f"{len(res.rows)} runs in {wall:.0f} s.*\n\n"
            )
            text = (Path(tmp) / "report.md").read_text()
            title, _, body = text.partition("\n")
            if "armature" in spec:  # the same arm as another page: the title says how it differs
                title = title.replace("? —", f" with {spec['armature']:g} kg m² drive armature? —")
            (DOCS / "bench" / f"{key}_report.md").write_text(f"{title}\n\n{stamp}{body}")
            shutil.copy(Path(tmp) / "heatmap.png", DOCS / "bench" / f"{key}_heatmap.png")
        best = res.recommended or "none (every law went wrong somewhere: see the report)"
        rows.append([key, best, f"[report]({Path('..') / 'bench' / (key + '_report.md')})"])
        print(f"{key}: {res.recommendation}", flush=True)
    if not args:
        write_page(
            DOCS / "benchmarks" / "recommendations.md",
            "Which law the bench recommends, arm by arm",
            "The default bench (every law × every scenario, the torque clipped at the drives' "
            f"limits, {T:g} s runs, {seeds} seed(s) of each scenario a seed changes) on each "
            "arm; a law its drives clip in more "
            "than 5 % of a scenario's samples is not recommended. Each report gives the "
            "tables behind its verdict.",
            ["arm", "recommended", "report"],
            rows,
            command="python benchmarks/bench_arms.py" + (" --quick" if quick else ""),
        )


if __name__ == "__main__":
    main()
