"""The evaluation as text: metric lines for a terminal, the Markdown report of a data set
and the comparison of several reports."""

from __future__ import annotations

from .metrics import (DEFAULT_MAX_ANGLE, DEFAULT_N_POSES, INFLUENCE_THRESHOLD, PAPER_BINDING,
                      SHAPE_DIAMETER_RAYS)
from .rigs import METRICS


#: What each metric means, for people: (name shown, unit, meaning). Distances are divided by
#: the longest side of the mesh's bounding box, so they compare across models.
METRIC_WORDS = {
    "n_joints": ("joints", "", "joints of the predicted rig"),
    "n_joints_reference": ("reference joints", "", "deforming joints of the reference rig"),
    "joint_ratio": ("joint ratio", "", "predicted joints / reference joints (1 = as many)"),
    "cd_j2j": ("CD-J2J", "box", "joint to nearest joint, mean of both ways (lower is better)"),
    "cd_j2b": ("CD-J2B", "box", "joint to nearest bone of the other rig, both ways"),
    "cd_b2b": ("CD-B2B", "box", "bone to nearest bone, mean along the bones, both ways"),
    "joint_precision": ("joint precision", "share", "predicted joints near a reference joint"),
    "joint_recall": ("joint recall", "share", "reference joints near a predicted joint"),
    "joint_iou": ("joint IoU", "share", "matched pairs / all joints of both (one-to-one)"),
    "joint_precision_1to1": ("precision 1:1", "share",
                             "predicted joints in a one-to-one match"),
    "joint_recall_1to1": ("recall 1:1", "share", "reference joints in a one-to-one match"),
    "skin_l1": ("skin L1", "0-2", "mean L1 distance of the weights per vertex (0 = equal)"),
    "skin_precision": ("skin precision", "share",
                       "predicted influences that the reference has too"),
    "skin_recall": ("skin recall", "share", "reference influences that we have too"),
    "deform_mean": ("deform mean", "box", "mean vertex distance between the two rigs' poses"),
    "deform_max": ("deform max", "box", "largest vertex distance between the two rigs' poses"),
    "body_plan": ("body plan", "", "ours"),
    "body_plan_reference": ("artist's plan", "", "read from the artist's bone names"),
    "role_accuracy": ("role accuracy", "share",
                      "artist's core joints (hips, head, limbs) our joint of the same role "
                      "lies within 0.05 of"),
    "roles_scored": ("roles scored", "", "artist's core joints whose names give their role"),
    "side_swaps": ("side swaps", "", "left and right swapped (0 = never)"),
}


_UNITS = {"box": "x the longest side of the mesh's box", "share": "of 1 (higher is better)",
          "0-2": "in [0, 2]", "": ""}


def metric_lines(metrics: dict) -> list:
    """One line per metric, for a terminal: its name, value, unit and meaning.

    Parameters
    ----------
    metrics : dict
        As returned by :func:`evaluate_rig` or :func:`evaluate_files`.

    Returns
    -------
    list of str
        ``"CD-J2J            0.0123  x the longest side of the mesh's box: joint to ..."``;
        metrics without words keep their key.
    """
    lines = []
    for key, value in metrics.items():
        name, unit, meaning = METRIC_WORDS.get(key, (key, "", ""))
        shown = f"{value:.4f}" if isinstance(value, float) else str(value)
        words = "; ".join(w for w in (_UNITS.get(unit, unit), meaning) if w)
        lines.append(f"{name:<17} {shown:>8}" + (f"  {words}" if words else ""))
    return lines


_COLUMNS = (
    ("n_joints", "joints", "d"), ("n_joints_reference", "artist", "d"),
    ("joint_ratio", "ratio", ".2f"), ("cd_j2j", "CD-J2J", ".4f"), ("cd_j2b", "CD-J2B", ".4f"),
    ("cd_b2b", "CD-B2B", ".4f"), ("joint_precision", "prec.", ".2f"),
    ("joint_recall", "recall", ".2f"), ("joint_iou", "IoU", ".2f"),
    ("joint_precision_1to1", "P 1:1", ".2f"), ("joint_recall_1to1", "R 1:1", ".2f"),
    ("skin_l1", "skin L1", ".3f"), ("skin_l1_paper", "L1 paper", ".3f"),
    ("skin_precision", "skin P", ".2f"), ("skin_recall", "skin R", ".2f"),
    ("deform_mean", "deform", ".4f"), ("deform_max", "deform max", ".4f"),
    ("body_plan_reference", "artist's plan", "s"), ("body_plan", "plan", "s"),
    ("role_accuracy", "roles", ".2f"), ("side_swaps", "swaps", "d"),
    ("seconds", "s", ".1f"),
)


def _cell(value, fmt):
    if value is None:
        return "–"
    if fmt == "d":
        return str(int(value)) if float(value).is_integer() else f"{value:.1f}"
    return format(value, fmt)


def _effective_line(options) -> str:
    if not options:
        return ""
    keys = ("method", "binding", "joints_per_vertex", "voxel_size", "n_rays", "directions",
            "backend")
    shown = ", ".join(f"`{k}={options[k]}`" for k in keys if k in options)
    return f" In effect: {shown}." if shown else ""


def format_report(report: dict) -> str:
    """The Markdown of a :func:`evaluate_dataset` report: a row per model, mean and median.

    Parameters
    ----------
    report : dict
        As returned by :func:`evaluate_dataset` (or read back from ``report.json``).

    Returns
    -------
    str
    """
    rows = report["models"]
    columns = [c for c in _COLUMNS if any(c[0] in r for r in rows.values())]
    lines = [
        "# forcerig against artists' rigs",
        "",
        f"Data: `{report['dataset']}` ({len(rows)} models). Options: "
        + (", ".join(f"`{k}={v}`" for k, v in report["options"].items()) or "defaults") + "."
        + _effective_line(report.get("rig_options")),
        "",
        "Distances are divided by the longest side of the mesh's bounding box. A joint matches "
        "within " + ("" if report.get("tolerance_factor", 1.0) == 1.0
                     else f"{report['tolerance_factor']:g} times ")
        + "the local shape diameter at the artist's joint (twice the median ray distance "
        f"to the surface over {SHAPE_DIAMETER_RAYS} directions); *prec.* and *recall* count "
        "every joint within it, *IoU* (and *P 1:1*, *R 1:1*) the pairs of a one-to-one "
        "matching. Skinning metrics bind our "
        "weights to the artist's skeleton; *L1 paper* is the paper's straight-line binding "
        f"(`{PAPER_BINDING}`) there; influences count above {INFLUENCE_THRESHOLD:g}; *deform* is "
        f"the mean (and max) vertex distance over {report.get('n_poses', DEFAULT_N_POSES)} "
        f"random poses (each joint up to {report.get('max_angle', DEFAULT_MAX_ANGLE):g} degrees, "
        "seeded) between linear blend skinning with our weights and with the artist's.",
        "",
        "| model | " + " | ".join(c[1] for c in columns) + " |",
        "|---|" + "---:|" * len(columns),
    ]
    for name, row in rows.items():
        if "error" in row:
            lines.append(f"| {name} | failed: {row['error']} |" + " |" * (len(columns) - 1))
            continue
        lines.append(f"| {name} | " + " | ".join(_cell(row.get(k), f) for k, _, f in columns) + " |")
    for statistic in ("mean", "median"):
        values = report["statistics"].get(statistic, {})
        cells = [_cell(values.get(k), ".2f" if f == "d" else f) if f != "s" else ""
                 for k, _, f in columns]
        lines.append(f"| **{statistic}** | " + " | ".join(cells) + " |")
    lines += ["", "## Quality goals", "",
              "What forcerig aims for on artists' rigs (distances as above):", ""]
    for target in report.get("targets", []):
        value = target["value"]
        shown = f"{value:.4g}" if isinstance(value, float) else str(value)
        mark = {True: "met", False: "**not met**", None: "not measured"}[target["met"]]
        lines.append(f"- {target['target']}: {shown} — {mark}")
    if any(r.get("picture") for r in rows.values()):
        lines += ["", "## Pictures", "",
                  "Ours in red, the artist's in blue, over the mesh from the front and the side.",
                  ""]
        lines += [f"- [{name}]({row['picture']})" for name, row in rows.items()
                  if row.get("picture")]
    return "\n".join(lines) + "\n"


def summary_text(report: dict) -> str:
    """A few lines for a terminal: medians and the quality goals met, from a dataset report."""
    median = report["statistics"].get("median", {})
    shown = ", ".join(f"{METRICS.get(k, k)} {median[k]:.3f}" for k in
                      ("cd_j2j", "cd_b2b", "joint_precision", "joint_recall", "joint_ratio",
                       "skin_l1") if k in median)
    met = [t for t in report["targets"] if t["met"] is not None]
    failed = [n for n, r in report["models"].items() if "error" in r]
    lines = [f"models:    {len(report['models'])}" + (f" ({len(failed)} failed: "
                                                      f"{', '.join(failed)})" if failed else ""),
             f"median:    {shown}",
             f"goals:     {sum(t['met'] for t in met)} of {len(met)} quality goals met "
             "(listed under 'Quality goals' in report.md)"]
    return "\n".join(lines)


def format_comparison(reports: dict) -> str:
    """A Markdown table of the medians (and worst cases) of several dataset reports.

    Parameters
    ----------
    reports : dict of str to dict
        Label (e.g. ``"paper"``, ``"forcerig"``) to a :func:`evaluate_dataset` report.

    Returns
    -------
    str
        One row per metric, one column per report, then the targets each meets.
    """
    labels = list(reports)
    names = {**METRICS, "skin_l1_paper": "skin L1, paper's binding"}
    rows = [("median", k, names.get(k, k)) for k in
            ("cd_j2j", "cd_j2b", "cd_b2b", "joint_precision", "joint_recall", "joint_iou",
             "joint_precision_1to1", "joint_recall_1to1", "joint_ratio", "skin_l1",
             "skin_l1_paper", "skin_precision", "skin_recall", "deform_mean", "deform_max")]
    rows += [("max", "cd_j2j", "CD-J2J (worst model)"),
             ("max", "joint_ratio", "joint ratio (worst model)")]
    lines = ["| median over models | " + " | ".join(labels) + " |",
             "|---|" + "---:|" * len(labels)]
    for statistic, key, text in rows:
        cells = []
        for label in labels:
            value = reports[label]["statistics"].get(statistic, {}).get(key)
            cells.append("–" if value is None else f"{value:.4f}" if "cd_" in key
                         or "deform" in key else f"{value:.3f}")
        if any(c != "–" for c in cells):
            lines.append(f"| {text} | " + " | ".join(cells) + " |")
    met = []
    for label in labels:
        targets = [t for t in reports[label].get("targets", []) if t["met"] is not None]
        met.append(f"{sum(t['met'] for t in targets)} of {len(targets)}")
    lines.append("| targets met | " + " | ".join(met) + " |")
    return "\n".join(lines) + "\n"
