"""What the paper reports (paper/ahc-paper.txt), for report.md to set beside our numbers.

The paper's published results, not settings: constants on purpose.
"""

from __future__ import annotations

# The paper's three policies by (velocity curriculum, energy gate, payload): AHC (§III), its
# ablation without the gate, "AHC (w/o)" (§V-B), both with the staged payload curriculum, and
# the Walk-These-Ways grid baseline (§IV-A, no r_en), trained on "the same payload
# randomization range" (§V-A) without AHC's stages.
AHC, AHC_WO, WTW = "AHC", "AHC w/o", "WTW"
# Not one of the paper's: AHC with r_en in the reward but not in the success test, the arm that
# splits AHC's saving over AHC w/o into the gate's and the reward term's (variant=ahc_reward_only).
AHC_REWARD_ONLY = "AHC reward-only"
# Looked up with a run's choices, where a group may be missing (None).
PAPER_VARIANTS: dict[tuple[str | None, ...], str] = {
    ("elo", "on", "staged"): AHC,
    ("elo", "off", "staged"): AHC_WO,
    ("grid", "off", "fixed"): WTW,
    ("elo", "reward_only", "staged"): AHC_REWARD_ONLY,
}
PAPER_ORDER = (AHC, AHC_REWARD_ONLY, AHC_WO, WTW)

# §V-A, Fig 5 top (simulation, 100 trials): the largest payload each policy still runs with.
SIM_MAX_PAYLOAD_KG = {AHC: 21.0, WTW: 17.0}

# §V-B, Fig 6 (simulation): AHC's power relative to AHC (w/o), averaged over the tested
# payloads at 1 and 2 m/s, and its largest saving.
POWER_SAVING_AVG_PCT = -20.5
POWER_SAVING_PEAK_PCT = -41.16

# §V-D, Fig 8 right (real Go2): mean speed under a 3 m/s command carrying 12 kg.
REAL_ROBOT_VX_CMD = 3.0
REAL_ROBOT_PAYLOAD_KG = 12.0
REAL_ROBOT_MEAN_SPEED = {AHC: 2.20, WTW: 1.53}

# Table II (real Go2): mean speed (m/s) under a 1 m/s command per payload (kg); None is the
# paper's ×, a failure to complete the course.
TABLE2_PAYLOADS_KG = (13, 14, 15, 16, 17, 18, 19, 20)
TABLE2_MEAN_SPEED = {
    AHC: (0.88, 0.88, 0.90, 0.87, 0.90, 0.84, 0.88, None),
    WTW: (0.86, 0.87, 0.83, 0.77, 0.79, None, None, None),
}
TABLE2_VX_CMD = 1.0

# What the figures show in the paper (its Figs 3, 5, 6, 7), in its own words, abridged.
FIGURE_CLAIMS = {
    "fig3": (
        "AHC's sampling distribution follows the performance frontier (higher v_x over training, "
        "back to low speeds for a while after the payload stage change near 15k iterations); "
        "WTW's converges to an almost uniform distribution over the unlocked speeds."
    ),
    "fig5": (
        "AHC reaches a higher maximum forward speed than WTW at every payload and keeps running up "
        "to 21 kg (WTW: 17 kg); both track well at low speed, WTW's error grows sharply at high "
        "speed and payload while AHC's stays low."
    ),
    "fig6": (
        "AHC has a lower CoT and power than AHC (w/o) and WTW at every payload at 1 and 2 m/s: "
        "-20.5 % power on average, -41.16 % at best; AHC (w/o) is close to WTW, so the saving "
        "comes from the gate, not from the curriculum."
    ),
    "fig7": (
        "AHC's command area grows faster and ends larger than WTW's, and its mean reward is "
        "higher throughout training."
    ),
}
