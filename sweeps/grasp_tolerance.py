"""How far from ``ready`` a straight grasp still holds in MuJoCo (docs/notes/learning_robosuite.md): the hand offset
along or across the fingers' closing axis, or tilted about it or about the other horizontal axis, held through a
resolved-rate descent to the expert's grasp point, then 15 steps closing and the expert's lift; held and lifted out of
6 problems (seeds 1000-1005) per object and variant.

    python sweeps/grasp_tolerance.py grasp_tolerance.json      # about 8 minutes on one core
"""

import json
import sys

from tamp_ocp.domains import make_domain
from tamp_ocp.domains.robosuite.probes import straight_grasp

VARIANTS = ([("exact", (0, 0), (0, 0))] + [(f"along {d}", (d, 0), (0, 0)) for d in (0.015, 0.025, 0.035)]
            + [(f"across {d}", (0, d), (0, 0)) for d in (0.015, 0.025, 0.035)]
            + [(f"tilt_fingers {a}", (0, 0), (a, 0)) for a in (0.25, 0.35, 0.45)]
            + [(f"tilt_other {a}", (0, 0), (0, a)) for a in (0.25, 0.35, 0.45)])


def main(out: str) -> None:
    result = {}
    for o in ("cereal", "milk"):
        domain = make_domain("robosuite", objects=[o])
        sim = domain.make_sim()
        for name, offset, tilt in VARIANTS:
            held = sum(straight_grasp(domain, sim, domain.sample_problem(s), o, offset=offset, tilt=tilt) for s in range(1000, 1006))
            result[f"{o} {name}"] = held
            print(f"{o} {name}: {held}/6", flush=True)
    with open(out, "w") as f:
        json.dump(result, f, indent=1)


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "grasp_tolerance.json")
