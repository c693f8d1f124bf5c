"""Regenerate the via-point figures of docs/via.md (docs/img/via_*.png): python docs/img/make_via_images.py.

The worked example of docs/via.md: start (-0.15, 0.35), end (0.20, 0.40), via point (0.05, 0.48) m,
horizontal plane, CTC with the Gomi-Osu viscosity, T = 0.77 s, initial via time 0.25 s.
"""

from pathlib import Path

import armtraj
from armtraj.plotting.solve import plot_time_convergence, plot_via

OUT = Path(__file__).resolve().parent
DPI = 100  # the docs show them at page width; 100 dpi keeps the repository small

S, E, T, V = (-0.15, 0.35), (0.20, 0.40), 0.77, [(0.05, 0.48)]


def main() -> None:
    runs = {
        "wada065": armtraj.solve_via("ctc", S, E, T, V, via_times=[0.25], times="wada2004", throw=False),
        "wada020": armtraj.solve_via(
            "ctc", S, E, T, V, via_times=[0.25], times="wada2004", time_options=armtraj.TimeOptions(beta=0.2)
        ),
        "wada012": armtraj.solve_via(
            "ctc", S, E, T, V, via_times=[0.25], times="wada2004", time_options=armtraj.TimeOptions(beta=0.12)
        ),
        "optimal": armtraj.solve_via("ctc", S, E, T, V, via_times=[0.25], times="optimal"),
    }
    for key, r in runs.items():
        plot_time_convergence(r, OUT / f"via_conv_{key}.png", dpi=DPI)
    plot_via(runs["optimal"], OUT / "via_ctc_optimal.png", dpi=DPI)
    plot_via(runs["wada065"], OUT / "via_ctc_wada065.png", dpi=DPI)
    plot_via(armtraj.rescale(runs["optimal"], 0.5), OUT / "via_ctc_rescaled.png", dpi=DPI)


if __name__ == "__main__":
    main()
