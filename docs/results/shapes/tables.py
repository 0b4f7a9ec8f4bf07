"""The per-class table of docs/shapes.md from an `evaluate --suite shapes --controller both
--json` file: agent beside PID, mean over each class's profiles (worst in brackets)."""

import json
import sys

FIGURES = (
    ("theta_error_mean_deg", "mean abs theta error, deg", "{:.3f}"),
    ("theta_nmae", "nMAE", "{:.3f}"),
    ("control_activity_deg_s", "activity (mean abs elevator rate), deg/s", "{:.3f}"),
    ("control_smoothness", "HF share (>= 1 Hz)", "{:.3f}"),
    ("control_second_difference_deg_s2", "mean abs 2nd difference, deg/s^2", "{:.1f}"),
)


def main(path: str) -> None:
    data = json.loads(open(path, encoding="utf-8").read())
    agent, pid = data["summary"], data["pid"]["summary"]
    groups = [*agent.get("by_class", {}).items(), ("all", agent)]  # a suite without classes: all
    print(f"{data['agent']} beside the PID on suite {data['suite']} ({agent['profiles']} "
          f"profiles; {data['aircraft']}); per class: mean over its profiles, agent / PID")
    print()
    print("| class (profiles) | " + " | ".join(h for _, h, _ in FIGURES) + " |")
    print("|---|" + "---|" * len(FIGURES))
    for name, a in groups:
        p = pid if name == "all" else pid["by_class"][name]
        cells = [f"{fmt.format(a['mean'][k])} / {fmt.format(p['mean'][k])}"
                 for k, _, fmt in FIGURES]
        print(f"| {name} ({a['profiles']}) | " + " | ".join(cells) + " |")
    print()
    print(f"outside the envelope: agent {agent['outside_envelope_count']}, PID "
          f"{pid['outside_envelope_count']}; load factor outside the band (worst share of "
          f"steps): agent {agent['worst']['load_factor_outside_share']:.3f}, PID "
          f"{pid['worst']['load_factor_outside_share']:.3f}; lowest altitude: agent "
          f"{agent['worst']['altitude_min_m']:.1f} m, PID {pid['worst']['altitude_min_m']:.1f} m")


if __name__ == "__main__":
    main(sys.argv[1])
