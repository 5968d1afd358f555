"""Learn the body stage's shipped tables (``src/forcerig/data/body.json``) from every
artist-rigged model of ``../shared/data``.

    python benchmarks/train_body.py                  # rebuild the shipped tables
    python benchmarks/train_body.py -o out/body.json

The rigs are those of :mod:`body_data` (the four ``rigged*`` folders, their fields cached), the
roles of the artist's joints read from their names (:func:`forcerig.body.names.roles_of`), the
plans those of ``benchmarks/body_plans.json`` and the orientation the rigs' own (as in
:mod:`body_quality`, which scores tables fitted the same way on the other packs only).
The joint mode of each plan (``joints``: the structure placed by anatomy, the curve skeleton
with roles, or both: :func:`forcerig.body.tables.choose_joints`) is chosen on every rig scored
with the tables of the other packs. ``forcerig train --body-tables`` relearns the proportions
from a studio's folder of rigs and keeps the shipped joint modes.
"""

from __future__ import annotations

import argparse
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
SHIPPED = os.path.normpath(os.path.join(HERE, "..", "src", "forcerig", "data", "body.json"))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("-o", "--output", default=SHIPPED)
    args = parser.parse_args(argv)
    import body_data
    import body_quality
    from forcerig.body.tables import save_tables

    if not os.path.isdir(body_data.DATA) or not os.path.exists(body_data.PLANS):
        print("train_body: ../shared/data or benchmarks/body_plans.json missing; skipped")
        return 0
    models = body_data.model_list()
    entries = body_data.entries(models)
    prepared = body_quality.prepare(models, entries)
    tables = body_quality.fit(prepared, range(len(models)))
    # How each plan's joints are made: chosen on every rig scored with the other packs'
    # tables (body_quality.py scores the same choice made on the other packs only).
    tables["joints"] = body_quality.held_out_joints(models, entries, prepared)
    used = [f"{m[0]}/{m[1]} ({m[3]})" for m, p in zip(models, prepared) if "rows" in p]
    tables["meta"] = {"rigs": len(used), "source": "../shared/data rigged*", "models": used}
    save_tables(tables, args.output)
    print(f"wrote {args.output} ({len(used)} rigs)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
