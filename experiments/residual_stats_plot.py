"""Draw the deployed residual along the base action against training episodes, one line per seed, next to the
learning curve: the runs of ``batched_seeds.py --residual-stats`` (JSON files ``<model>_seed<k>.json``).

    python experiments/residual_stats_plot.py experiments/results/irrl_basins/defaults_orca --out along.png
"""

from __future__ import annotations

import argparse
import glob
import json
import os


def main() -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("folders", nargs="+")
    parser.add_argument("--out", required=True)
    args = parser.parse_args()
    fig, axes = plt.subplots(2, len(args.folders), figsize=(5 * len(args.folders), 6), squeeze=False, sharex=True)
    for column, folder in enumerate(args.folders):
        records = []
        for path in glob.glob(os.path.join(folder, "*_seed*.json")):
            with open(path) as handle:
                records.append(json.load(handle))
        for index, record in enumerate(sorted(records, key=lambda r: r["seed"])):
            curve = [point for point in record["curve"] if "deployed_along" in point]
            if not curve:
                continue
            episodes = [point["episode"] for point in curve]
            final = record["final"]["success"]
            label = f"seed {record['seed']} (final {final:.3f})"
            color = plt.get_cmap("tab20")(index % 20)
            axes[0][column].plot(episodes, [point["success"] for point in curve], marker=".", label=label, color=color)
            axes[1][column].plot(episodes, [point["deployed_along"] for point in curve], marker=".", color=color)
        axes[0][column].set_title(os.path.basename(os.path.normpath(folder)))
        axes[0][column].set_ylabel("success, first 100 test cases")
        axes[0][column].legend(fontsize=6, ncol=2, loc="lower right")
        axes[1][column].axhline(0.0, color="grey", linewidth=0.8)
        axes[1][column].set_ylabel("deployed residual along the base ([-1, 1])")
        axes[1][column].set_xlabel("training episodes")
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
