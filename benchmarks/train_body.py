"""Learn the body stage's tables (``src/forcerig/data/body.json``) from the artists' rigs, and
measure them under grouped cross-validation by source pack.

    python benchmarks/train_body.py            # rebuild the shipped tables from all rigs
    python benchmarks/train_body.py --cv       # cross-validated figures per plan (5 folds)

The rigs are those of ``benchmarks/body_data.py`` (the four ``rigged*`` folders of
``../shared/data``); each artist joint's role comes from its name
(:func:`forcerig.body.names.roles_of`), each model's plan from ``benchmarks/body_plans.json``;
the orientation is the models' own (all are Y-up; the facing is read off the artist's left and
right joints). ``forcerig train`` does the same from a studio's folder of rigs.
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
SHIPPED = os.path.normpath(os.path.join(HERE, "..", "src", "forcerig", "data", "body.json"))


def artist_roles(entry: dict, plan: str) -> list:
    import interim_roles  # INTERIM until forcerig.body.names lands

    return interim_roles.roles_of(entry["names"], plan)


def true_body(entry: dict, plan: str, roles):
    """The model's plan with its own orientation: up +Y, front from the artist's sides."""
    from forcerig.results import Body

    pos = np.asarray(entry["reference"].positions, dtype=np.float64)
    up = np.array([0.0, 1.0, 0.0])
    left = [p for r, p in zip(roles, pos) if r and r.endswith(".L")]
    right = [p for r, p in zip(roles, pos) if r and r.endswith(".R")]
    front = np.array([0.0, 0.0, 1.0])
    if left and right:
        side = np.mean(left, axis=0) - np.mean(right, axis=0)
        side[1] = 0.0
        if np.linalg.norm(side) > 0:
            side /= np.linalg.norm(side)
            front = np.cross(side, up)
    return Body(plan=plan, confidence=1.0, up=up, front=front)


def prepare(models, entries) -> list:
    """Per model: roles, body, interior, limb paths, training rows."""
    from forcerig.body.anatomy import limb_paths, role_rows
    from forcerig.body.placing import body_interior

    out = []
    for (folder, name, pack, plan), e in zip(models, entries):
        roles = artist_roles(e, plan)
        body = true_body(e, plan, roles)
        item = {"roles": roles, "body": body, "plan": plan}
        if plan in ("humanoid", "quadruped", "winged", "multilegged", "limbless"):
            interior = body_interior(e["field"].model, body, e["field"])
            paths = limb_paths(interior, plan)
            item.update(interior=interior,
                        rows=role_rows(interior, paths, plan, roles,
                                       e["reference"].positions))
        out.append(item)
    return out


def fit(prepared, indices) -> dict:
    from forcerig.body.tables import fit_tables

    by_plan: dict = {}
    for i in indices:
        if "rows" in prepared[i]:
            by_plan.setdefault(prepared[i]["plan"], []).append(prepared[i]["rows"])
    return fit_tables(by_plan, meta={"rigs": len(indices)})


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cv", action="store_true", help="cross-validated figures instead")
    parser.add_argument("--folds", type=int, default=5)
    parser.add_argument("-o", "--output", default=SHIPPED)
    args = parser.parse_args(argv)
    import body_data

    models = body_data.model_list()
    entries = body_data.entries(models)
    prepared = prepare(models, entries)
    if args.cv:
        import body_eval

        results = body_eval.crossvalidate(models, entries, prepared, args.folds)
        print(body_eval.table(models, results))
        return 0
    from forcerig.body.tables import save_tables

    tables = fit(prepared, range(len(models)))
    tables["meta"] = {"rigs": len(models), "source": "../shared/data rigged*"}
    save_tables(tables, args.output)
    print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
