"""Reading the gait-fold commands' `--json` files, shared by the round-check scripts of this folder."""
import json


def gait_rows(folder, arms, seeds):
    """``{(arm, seed, fold): row}`` from ``folder/gait-<arm>-<seed>.json`` (missing files skipped)."""
    rows = {}
    for arm in arms:
        for seed in seeds:
            try:
                with open(f"{folder}/gait-{arm}-{seed}.json") as fh:
                    for r in json.load(fh)["gait_folds"]:
                        rows[(arm, seed, r["fold"])] = r
            except FileNotFoundError:
                pass
    return rows


def metrics(row):
    """The judged fields of one gait-fold row (plain prediction of the held-out family, `hind_gap.plain`)."""
    p = row["hind_gap"]["plain"]
    g = p["hind_gap"]
    return dict(hind=p["iou_hind"], four=p["iou_mean"], order=p["order_accuracy"], gv=g["video_mean_ms"], gp=g["inferred_mean_ms"],
                r=g["correlation"], e1=p["hind_first_td_error_ms"]["mean"], e2=p["hind_second_td_error_ms"]["mean"],
                tta=row["mirror_tta"]["iou_mean"], steps=row["steps_done"], cpu=row["cpu_seconds_parent"], per=p["iou_per_limb"])


def print_rows(rows):
    for k in sorted(rows):
        x = metrics(rows[k])
        print(k, {a: (round(b, 4) if isinstance(b, float) else b) for a, b in x.items() if a != "per"},
              {a: round(b, 3) for a, b in x["per"].items()})
