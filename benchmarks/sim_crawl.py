"""Crawl tuning (issue 12, item 2): the eq. 7 crawl's measured speed over radius and frequency.

From the standard pose a continuous crawl of ``--cycles`` cycles of [gait.crawl] (radius and
frequency replaced) toward each lattice vector of ``--vectors`` (e1 and e2 are the two mirror
kinds of a crawl); speed = hub displacement along the vector from the end of the first cycle
to the start of the last, over that time (sim_trial.steady_crawl), beside the paper's
13.8 cm/s. Also the drift across the vector, the yaw per cycle and the eq. 9 energy per metre
(the robot file's [pneumatic] plant; ``--limbs-follow command`` takes it out of the bend).
The best setting in the paper's radius range is what [gait.crawl] and [costs] take.
``--set`` replaces other [gait.crawl] keys, e.g. ``--set anchor_sense_for_ccw=0;up_phi_rad=0``
for the first design (anchor and up limb straight).

    python benchmarks/sim_crawl.py [--rho 0.06,0.08,0.1] [--freqs 0.5,0.75,1.0] [--cycles 6]
        [--vectors 1,0;0,1] [--limbs-follow reached|command] [--set K=V[;K=V]]
"""

from __future__ import annotations

import argparse
import os
import sys
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sim_trial import START, steady_crawl  # noqa: E402

from executor.motion.config import load_gait  # noqa: E402
from executor.robot.file import load_robot  # noqa: E402
from executor.robot.pneumatic import load_pneumatic  # noqa: E402
from executor.world.bridge import planner_config  # noqa: E402
from sim_backend.model import load_sim_config  # noqa: E402
from sim_backend.pybullet_world import BulletWorld  # noqa: E402
from sim_backend.service import SimService  # noqa: E402

PAPER_CRAWL_CM_S = 13.8


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rho", default="0.06,0.08,0.1")
    ap.add_argument("--freqs", default="0.5,0.75,1.0")
    ap.add_argument("--cycles", type=float, default=6.0)
    ap.add_argument("--vectors", default="1,0;0,1", help="lattice vectors (dm,dn;...)")
    ap.add_argument("--limbs-follow", choices=("reached", "command"), default=None)
    ap.add_argument("--set", default="", metavar="K=V[;K=V]", help="other [gait.crawl] keys")
    args = ap.parse_args()
    robot, sim, gait = load_robot(), load_sim_config(), load_gait()
    gait = replace(gait, crawl=replace(gait.crawl, **_crawl_keys(args.set)))
    pneumatic = load_pneumatic()
    if args.limbs_follow:
        pneumatic = replace(pneumatic, limbs_follow=args.limbs_follow)
    lattice = planner_config().lattice
    vectors = [tuple(int(v) for v in s.split(",")) for s in args.vectors.split(";")]
    print(
        f"{args.cycles:g} cycles from the standard pose; [pneumatic] limbs_follow = "
        f"{pneumatic.limbs_follow}; load average {os.getloadavg()[0]:.2f}; paper "
        f"{PAPER_CRAWL_CM_S} cm/s; {args.set or '[gait.crawl] as in the robot file'}"
    )
    print("| rho m | f Hz | vector | cm/s along | cm/s across | m/cycle | yaw deg/cycle | J/m |")
    print("|---|---|---|---|---|---|---|---|")
    for rho in (float(v) for v in args.rho.split(",")):
        for f in (float(v) for v in args.freqs.split(",")):
            g = replace(gait, crawl=replace(gait.crawl, rho_m=rho, frequency_hz=f))
            for dm, dn in vectors:
                w = BulletWorld(robot=robot, sim=sim)
                try:
                    w.spawn(limbs=START.limbs, tips_xy=lattice.vertices(START.cell))
                    svc = SimService(
                        world=w, robot_name="r1", publish=lambda k, m: None, pneumatic=pneumatic
                    )
                    c = steady_crawl(
                        svc,
                        gait=g,
                        cycles=args.cycles,
                        to=(START.m + dm, START.n + dn, START.p),
                        lattice=lattice,
                        robot=robot,
                    )
                finally:
                    w.close()
                print(
                    f"| {rho:.2f} | {f:.2f} | {dm:+d},{dn:+d} | {100 * c.speed_m_s:.1f} | "
                    f"{100 * c.lateral_m_s:+.1f} | {c.m_per_cycle:.3f} | "
                    f"{c.yaw_deg_per_cycle:+.1f} | {c.energy_j_per_m:.0f} |",
                    flush=True,
                )


def _crawl_keys(spec: str) -> dict[str, float | int]:
    """``K=V;K=V`` as [gait.crawl] keys (integers stay integers: the senses)."""
    out: dict[str, float | int] = {}
    for item in filter(None, (i.strip() for i in spec.split(";"))):
        key, value = (p.strip() for p in item.split("="))
        out[key] = int(value) if value.lstrip("+-").isdigit() else float(value)
    return out


if __name__ == "__main__":
    main()
