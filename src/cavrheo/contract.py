"""Column names of the data contract (README, "Data contract").

Tools outside the project read these names: they are fixed. Stages may add columns
after them, never rename or drop one.
"""

FRAME_COLUMNS = (
    "frame",
    "time_s",
    "detected",
    "area_mm2",
    "perimeter_mm",
    "r_eff_mm",
    "major_mm",
    "minor_mm",
    "ar",
    "angle_deg",
    "centroid_x_mm",
    "centroid_y_mm",
)

PRESSURE_COLUMNS = ("time_s", "pressure_kpa")

MECHANICS_COLUMNS = (
    "time_ms",
    "radius_mm",
    "stretch",
    "model",
    "wall_stress_elastic_kpa",
    "wall_stress_viscous_kpa",
    "rp_elastic_kpa",
    "rp_viscous_kpa",
    "rp_surface_kpa",
    "rp_inertia_kpa",
    "pressure_kpa",
)

MECHANICS_MODELS = ("closed_form", "fe_1d", "fe_axisym")

VERIFICATION_COLUMNS = ("check", "expected", "got", "rel_error", "model", "cpu_s")

SAMPLE_COLUMNS = (
    "sample",
    "gel",
    "batch",
    "rate_ul_min",
    "status",
    "reason",
    "pc_kpa",
    "gc_j_m2",
    "t_init_s",
    "r0_mm",
    "r1_mm",
    "tau_ms",
    "fit_r2",
    "t_ar_turn_ms",
    "ar_turn_kind",
    "ar_at_turn",
    "t_gvg_min_ms",
    "deborah",
    "r_min_mm",
    "elastoadhesive_um",
)

STATUSES = ("ok", "flagged", "failed")
AR_TURN_KINDS = ("minimum", "plateau", "none")

# Per-gel x rate quantities of Tables 3 and 4 ({quantity}_mean, {quantity}_sd columns).
TABLE3_QUANTITIES = ("pc_kpa", "gc_j_m2", "t_init_s", "t_ar_turn_ms", "t_gvg_min_ms")
TABLE4_QUANTITIES = ("r0_mm", "r1_mm", "tau_ms", "r_min_mm")
