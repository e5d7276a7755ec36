"""The study's printed numbers, and the reference checks derived from them.

One home for every value the paper tables give (docs/physics.md, "Reference checks"):
the demo generator draws its truth from them, the verification table and the tests
compare against them. Units are in the names; per-rate tables are keyed by the
inflation rate in ul/min. Nothing here is a default of the workflow's configuration:
the gel constants a run uses come from ``config/config.yaml`` (whose shipped values
happen to be these).
"""

from __future__ import annotations

__all__ = [
    "CHECK_VISCOSITY_PA_S",
    "GC_CHECKS",
    "GELS",
    "GVG_MIN_TIME_E_MS",
    "NEEDLE_INNER_RADIUS_UM",
    "RATES_UL_MIN",
    "RELAXATION_STRAIN",
    "TABLE1_C10_KPA",
    "TABLE1_C10_MEAN_E_KPA",
    "TABLE2_PRONY",
    "TABLE3_GC_J_M2",
    "TABLE3_GVG_MIN_E_MS",
    "TABLE3_INFLECTION_E_MS",
    "TABLE3_PC_KPA",
    "TABLE4_GROWTH",
    "TABLE_S1_COMPRESSION",
    "TAU2_MIN",
    "YOUNGS_MODULUS_KPA",
]

GELS = ("E", "VE")
RATES_UL_MIN = (500, 1000, 2000, 4000, 6000, 8000)

# Needle inner radius r of eq. 10 (um).
NEEDLE_INNER_RADIUS_UM = 150.0
# Young's modulus E per gel (kPa), printed with Table 1.
YOUNGS_MODULUS_KPA = {"E": 12.58, "VE": 13.09}

# Table 1: neo-Hookean C10 per specimen (kPa).
TABLE1_C10_KPA = {"E": (2.12, 2.13, 2.42, 1.71), "VE": (2.06, 1.84, 2.05, 1.97)}
# The E-gel mean C10 (kPa) the mechanics checks use as their reference gel.
TABLE1_C10_MEAN_E_KPA = 2.095

# Table 2: two-term Prony series, (g1, g2, tau1 (min), tau2 (min)) per gel.
TABLE2_PRONY = {"E": (0.14, 0.19, 9.8, 133.1), "VE": (0.19, 0.21, 9.4, 90.4)}
# Table 2's slow relaxation time (min), the Deborah number's tau2.
TAU2_MIN = {gel: prony[3] for gel, prony in TABLE2_PRONY.items()}
# Engineering strain held in the relaxation tests.
RELAXATION_STRAIN = 0.10

# Table 3: critical pressure Pc, (mean, sd) in kPa per gel and rate.
TABLE3_PC_KPA = {
    "E": {
        500: (11.39, 0.49),
        1000: (11.39, 0.27),
        2000: (12.10, 0.49),
        4000: (11.78, 0.48),
        6000: (11.70, 1.34),
        8000: (12.34, 1.60),
    },
    "VE": {
        500: (14.85, 0.85),
        1000: (16.42, 1.57),
        2000: (15.39, 0.36),
        4000: (15.48, 0.89),
        6000: (15.40, 0.13),
        8000: (15.39, 0.60),
    },
}
# Table 3: mean fracture energy Gc (J/m^2) per gel and rate.
TABLE3_GC_J_M2 = {
    "E": {500: 1.48, 1000: 1.48, 2000: 1.67, 4000: 1.58, 6000: 1.57, 8000: 1.75},
    "VE": {500: 2.42, 1000: 2.97, 2000: 2.59, 4000: 2.63, 6000: 2.59, 8000: 2.59},
}
# Table 3: E-gel bubble inflection (AR minimum) time, (mean, sd) in ms per rate.
TABLE3_INFLECTION_E_MS = {
    500: (29.2, 7.2),
    1000: (43.1, 17.4),
    2000: (23.6, 10.5),
    4000: (44.4, 26.8),
    6000: (27.8, 9.6),
    8000: (20.8, 11.0),
}
# Table 3: E-gel "GVG_min time" (ms) per rate, measured on whole 240 fps frames.
TABLE3_GVG_MIN_E_MS = {
    500: 33.33,
    1000: 33.33,
    2000: 33.33,
    4000: 37.50,
    6000: 37.50,
    8000: 20.83,
}

# Table 4: growth law (eq. 12) constants (R0 (mm), R1 (mm), tau (ms)) per gel and rate.
TABLE4_GROWTH = {
    "E": {
        500: (0.87, 1.93, 27.58),
        1000: (0.75, 2.06, 23.69),
        2000: (0.81, 2.04, 26.66),
        4000: (0.94, 2.25, 30.94),
        6000: (0.98, 2.26, 32.93),
        8000: (0.46, 2.16, 15.20),
    },
    "VE": {
        500: (1.08, 2.96, 37.05),
        1000: (1.26, 3.67, 67.83),
        2000: (1.14, 3.48, 67.24),
        4000: (1.10, 3.46, 56.20),
        6000: (1.10, 3.56, 54.55),
        8000: (1.38, 3.45, 79.93),
    },
}

# ------------------------------------------------------------ derived reference checks

# GVG minimum t* = tau ln(5 R1 / (R0 + R1)) of Table 4's E-gel means (ms), to 0.1 ms.
GVG_MIN_TIME_E_MS = {500: 34.1, 1000: 30.8, 2000: 34.0, 4000: 39.0, 6000: 41.1, 8000: 21.5}
# Eq. 10 at Table 3's 500 ul/min Pc: gel -> (Pc (kPa), Gc (J/m^2), to 1e-3).
GC_CHECKS = {"E": (11.39, 1.477), "VE": (14.85, 2.413)}
# Table S1 scene: 78 % uniaxial compression (stretch 0.22) of the C10 = 2.095 kPa gel
# gives an engineering stress of -85.648 kPa (tension positive).
TABLE_S1_COMPRESSION = {"stretch": 0.22, "c10_kpa": 2.095, "stress_kpa": -85.648}
# Viscosity of the mechanics checks' reference gel (Pa s): inside the 5-10 Pa s range
# of the study's DMA, not a printed table value.
CHECK_VISCOSITY_PA_S = 7.0
